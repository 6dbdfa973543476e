"""The HTTP and WebSocket API of the live service (routers, schemas, dependencies, error handling)."""
