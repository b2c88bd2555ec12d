"""One router module per resource (ARCHITECTURE.md); ``server.api.app`` includes them."""
