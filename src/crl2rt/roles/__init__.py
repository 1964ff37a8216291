"""The role cores, sans-IO: plant, edge and cloud, each one object that takes datagrams and
``now`` and returns datagrams (links.py: the network side they share)."""
