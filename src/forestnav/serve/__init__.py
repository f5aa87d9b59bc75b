"""``forestnav serve``: an interactive planning page for one map.

:class:`MapSession` answers the queries (plan, map, layers, missions) without
any web framework; :func:`create_app` puts it behind HTTP (Starlette, from the
``serve`` extra: ``pip install 'forestnav[serve]'``).
"""

from __future__ import annotations

from typing import Any

from forestnav.serve.session import MapSession, RequestError, plan_document

__all__ = ["MapSession", "RequestError", "create_app", "plan_document"]


def create_app(session: MapSession) -> Any:
    """The ASGI app of ``session`` (imports Starlette only when called)."""
    # Starlette: an optional extra (forestnav[serve])
    from forestnav.serve.app import create_app as _create

    return _create(session)
