"""The wire protocol, sans-IO: datagram framing, messages, link state, weight chunks, handshake.

Byte layouts and rules: docs/protocol.md. Only ``udp.py`` touches sockets.
"""
