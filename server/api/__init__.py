"""The HTTP API: create_app, its dependencies and request guard, one router per resource."""
