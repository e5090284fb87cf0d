(function () {
  "use strict";
  // Draw every figure of the page from its JSON data block (rotequil-logs page layer).
  var blocks = document.querySelectorAll('script[type="application/json"][data-figure]');
  for (var i = 0; i < blocks.length; i++) {
    var block = blocks[i];
    var target = document.getElementById(block.getAttribute("data-figure"));
    var spec = JSON.parse(block.textContent);
    window.Plotly.newPlot(target, spec.data, spec.layout || {}, spec.config || {});
  }
})();
