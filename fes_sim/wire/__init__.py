"""What goes over the wire: the CDR encoding of the messages fes_sim publishes.

- :mod:`~fes_sim.wire.fields`: the float64[] fields of each message, in message order;
- :mod:`~fes_sim.wire.cdr`: templates and fixed layouts of the live messages the nodes send;
- :mod:`~fes_sim.wire.bulk_cdr`: the field specs and bulk decoding of recorded messages.

Pure Python and numpy: nothing here imports rclpy.
"""
