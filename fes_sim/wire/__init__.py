"""What goes over the wire: the CDR encoding of the messages fes_sim publishes and records.

- :mod:`~fes_sim.wire.fields`: the float64[] fields of each message, in message order;
- :mod:`~fes_sim.wire.primitives`: the field kinds, alignment, and the writer and
  reader of one message's fields;
- :mod:`~fes_sim.wire.layout`: :class:`~fes_sim.wire.layout.MessageLayout` (template,
  views, packing, matching, reading in place, one message or many), the one encoder
  (:func:`~fes_sim.wire.layout.encode_message`, a layout filled in) and the one decoder
  (:func:`~fes_sim.wire.layout.decode_message`);
- :mod:`~fes_sim.wire.messages`: the message specs, the layouts the nodes publish
  (named arrays, /tf, control messages, /clock) and the header readers.

Pure Python and numpy: nothing here imports rclpy.
"""
