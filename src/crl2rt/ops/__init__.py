"""What an operator runs around the roles: the loopback demo, soak, fuzz, network namespaces, scheduling."""
