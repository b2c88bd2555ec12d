"""One router module per resource (ARCHITECTURE.md); ``server.app`` includes them."""
