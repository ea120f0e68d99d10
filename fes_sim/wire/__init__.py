"""What goes over the wire: the CDR encoding of the messages fes_sim publishes and records.

- :mod:`~fes_sim.wire.fields`: the float64[] fields of each message, in message order;
- :mod:`~fes_sim.wire.cdr`: the one CDR codec: the field vocabulary, the message specs,
  :class:`~fes_sim.wire.cdr.MessageLayout` (template, views, matching, reading in place,
  one message or many) and the encoders and decoders built on it.

Pure Python and numpy: nothing here imports rclpy.
"""
