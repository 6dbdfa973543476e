"""The API's schemas, one module per thing they serve (each module imports only what it needs, so
:mod:`app.client` imports the response models without the request bodies' validation):

- :mod:`~app.api.schemas.base` — the strict request and closed response base classes
- :mod:`~app.api.schemas.tunables` — what every tunable means, with its unit
- :mod:`~app.api.schemas.requests` — the request bodies, their ranges (FIELD_RANGES) and whole numbers
- :mod:`~app.api.schemas.state` — ``StateOut``, the state and the answer of every write
- :mod:`~app.api.schemas.telemetry` — channels, columnar samples, events, scenarios, WebSocket frames
- :mod:`~app.api.schemas.runs` — recorded runs and the live recording
- :mod:`~app.api.schemas.adaptive` — the taught model and the loop analysis
- :mod:`~app.api.schemas.tools` — the tool's wear in the state and the tool records
- :mod:`~app.api.schemas.views` — NC block records, the produced surface, the 3D scene
- :mod:`~app.api.schemas.responses` — the error body and the responses each operation declares
"""
