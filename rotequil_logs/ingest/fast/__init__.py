"""Fast paths of the binary autopilot readers (ULog and DataFlash; the tlog reader has none yet).

Each module here keeps the format's own library for what it is good at
(definitions, formats, message tables) and decodes the bulk data records with
numpy: one walk over the record headers, then one gather per wanted message
type into a structured dtype. Anything a fast path does not understand falls
back to the library for that part and says so at ``DEBUG`` level.

The engine is chosen by :func:`rotequil_logs.ingest.engine.resolve_engine`.
"""
