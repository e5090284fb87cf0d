rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 25500000000
  files:
  - duration:
      nanoseconds: 25500000000
    message_count: 1591
    path: static_b45_quad1.db3
    starting_time:
      nanoseconds_since_epoch: 1772719201020000000
  message_count: 1591
  relative_file_paths:
  - static_b45_quad1.db3
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1772719201020000000
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 256
    topic_metadata:
      name: /quad1/mavros/battery
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/BatteryState
      type_description_hash: 
        RIHS01_4bee5dfce981c98faa6828b868307a0a73f992ed0789f374ee96c8f840e69741
  - message_count: 638
    topic_metadata:
      name: /quad1/mavros/local_position/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 638
    topic_metadata:
      name: /quad1/mavros/local_position/odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 26
    topic_metadata:
      name: /quad1/mavros/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: mavros_msgs/msg/State
      type_description_hash: 
        RIHS01_11ba7686163d22281871f1cb42557e8957407469b0be813bdb1a8922c66e3131
  - message_count: 26
    topic_metadata:
      name: /quad1/mavros/extended_state
      offered_qos_profiles: []
      serialization_format: cdr
      type: mavros_msgs/msg/ExtendedState
      type_description_hash: 
        RIHS01_19ff8d10f52aacba28d9879707d3195c9a9eff3af1ba2f7e40b55eea734e7b20
  - message_count: 7
    topic_metadata:
      name: /rosout
      offered_qos_profiles: []
      serialization_format: cdr
      type: rcl_interfaces/msg/Log
      type_description_hash: 
        RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac
  version: 9
