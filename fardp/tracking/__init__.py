"""Tracking: the lab API client (``Client``), imported lazily so ``import fardp.tracking`` stays cheap."""


def __getattr__(name):
    if name in ("Client", "ClientError"):
        from fardp.tracking import client

        return getattr(client, name)
    raise AttributeError(name)
