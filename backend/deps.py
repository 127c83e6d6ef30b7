"""Request dependencies: the one session per request (the only place that commits) and the settings.
Who is asking (the token, the role) is ``backend.auth.deps``."""
from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.settings import Settings


def after_commit(session: Session, fn: Callable[[], None]) -> None:
    """Run ``fn`` once the request's transaction has committed (e.g. send a Celery task)."""
    session.info.setdefault("after_commit", []).append(fn)


async def _session(request: Request) -> AsyncIterator[Session]:
    # Creating a Session does no I/O, so it happens on the event loop; the blocking end of the
    # request (commit or rollback, close) runs in one worker-thread hop.
    session = request.app.state.session_factory()
    try:
        yield session
    except BaseException:
        await run_in_threadpool(_rollback_and_close, session)
        raise
    callbacks = await run_in_threadpool(_commit_and_close, session)
    for fn in callbacks:  # e.g. a broker send: it may block for seconds when the broker is down
        await run_in_threadpool(fn)


def _commit_and_close(session: Session) -> list[Callable[[], None]]:
    try:
        session.commit()
        return session.info.pop("after_commit", [])
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


def _rollback_and_close(session: Session) -> None:
    try:
        session.rollback()
    finally:
        session.close()


# scope="function": commit before the response is sent, so a failed commit is a 500, never a 2xx.
SessionDep = Annotated[Session, Depends(_session, scope="function")]


def get_settings_dep(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings_dep)]
