"""ASGI entry point for uvicorn: ``uvicorn backend.asgi:app`` (settings from ``FARDP_*``)."""
from backend.app import create_app

app = create_app()
