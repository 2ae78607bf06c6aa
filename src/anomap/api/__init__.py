"""The HTTP API over the site catalog (docs/api.md): ``create_app(db_url, store)`` (app.py),
its response schemas (schemas.py), authentication and roles (auth.py), uploads (upload.py)
and the webhook delivery worker (webhooks.py). It imports jobs/ and catalog/; ``anomap serve``
(jobs/serve.py) runs it under uvicorn.
"""
