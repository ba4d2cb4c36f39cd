"""MCAP run logs: ``writer`` (RunLog: the channels and their per-step messages), ``templates``
(protobuf messages serialized for blocks of rows), ``rows`` and ``background`` (the simulation's
log rows, and the second process that writes long runs), ``schemas`` (our own message types),
``read`` (finding and decoding messages by channel and window) and ``load`` (DataFrames, blocks,
the summary `manip info` prints)."""
