"""The teaching web app (Starlette): the page, and a small JSON API over a :class:`TeachingSession`.

Routes (every answer is JSON but the page; a refused request is ``{"error": "..."}`` with
status 400 for a malformed request, 403 for a page that is not the run's teacher, 409 for a
request that does not fit the run's state, e.g. a second teacher or a step already labelled):

- ``GET /``: the page;
- ``POST /api/connect``: become the run's teacher, ``{"token": ...}``;
- ``GET /api/state?token=...&after=STEP``: what the page shows (with the token, also the
  heartbeat that keeps the seat; without, a read-only view); with ``after``, a long poll that
  answers as soon as the step shown is another one or anything changed (at most
  :data:`LONG_POLL` seconds), so the page shows a new step without a polling delay;
- ``POST /api/feedback`` ``{"token", "step", "label"}``: the person's +1 / -1 about ``step``;
- ``POST /api/control`` ``{"token", "action": "pause" | "resume" | "step" | "speed", "speed"}``;
- ``POST /api/leave`` ``{"token"}``: the page is closing (the run pauses).
"""

from __future__ import annotations

import json
from importlib import resources

import anyio.to_thread
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse
from starlette.routing import Route

from candere.teach.human import TeachError
from candere.teach.session import TeachingSession

MAX_BODY = 4096
"""Largest request body accepted, in bytes."""
LONG_POLL = 0.5
"""Longest wait of a long poll of ``/api/state``, in seconds."""


def error(status: int, message: str) -> JSONResponse:
    """A refusal: ``{"error": message}`` with ``status``."""
    return JSONResponse({"error": message}, status_code=status)


async def json_object(request: Request, *required: str) -> dict:
    """The request's JSON object body, with ``required`` keys; else :class:`TeachError` (400)."""
    body = await request.body()
    if len(body) > MAX_BODY:
        raise TeachError(400, f"request body is {len(body)} bytes; at most {MAX_BODY} are accepted")
    try:
        data = json.loads(body or b"null")
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise TeachError(400, "request body must be a JSON object, got invalid JSON") from None
    if not isinstance(data, dict):
        raise TeachError(400, f"request body must be a JSON object, got {type(data).__name__}")
    missing = [key for key in required if key not in data]
    if missing:
        raise TeachError(400, f"request is missing {', '.join(missing)} (needs {', '.join(required)})")
    return data


def page_html() -> str:
    """The teaching page (``candere/teach/static/index.html``)."""
    return resources.files("candere.teach").joinpath("static/index.html").read_text(encoding="utf-8")


def create_app(session: TeachingSession) -> Starlette:
    """The ASGI app serving ``session``."""
    human = session.human
    page = page_html()

    def refuse(refused: TeachError) -> JSONResponse:
        human.count_refusal()
        return error(refused.status, str(refused))

    async def index(request: Request) -> HTMLResponse:
        return HTMLResponse(page)

    async def connect(request: Request) -> JSONResponse:
        try:
            return JSONResponse({"token": human.connect()})
        except TeachError as refused:
            return refuse(refused)

    async def state(request: Request) -> JSONResponse:
        token, after = request.query_params.get("token"), request.query_params.get("after")
        try:
            if after is not None:
                if not after.lstrip("-").isdigit():
                    raise TeachError(400, f"after must be a step number, got {after!r}")
                await anyio.to_thread.run_sync(human.wait_for_news, int(after), LONG_POLL)
            if token is not None:
                human.heartbeat(token)
        except TeachError as refused:
            return refuse(refused)
        return JSONResponse(session.status())

    async def feedback(request: Request) -> JSONResponse:
        try:
            data = await json_object(request, "token", "step", "label")
            step = human.press(data["token"], data["step"], data["label"])
        except TeachError as refused:
            return refuse(refused)
        return JSONResponse({"step": step, "label": data["label"]})

    async def control(request: Request) -> JSONResponse:
        try:
            data = await json_object(request, "token", "action")
            human.control(data["token"], data["action"], data.get("speed"))
        except TeachError as refused:
            return refuse(refused)
        return JSONResponse({"paused": human.paused, "speed": human.speed})

    async def leave(request: Request) -> JSONResponse:
        try:
            data = await json_object(request, "token")
            human.leave(data["token"])
        except TeachError as refused:
            return refuse(refused)
        return JSONResponse({"paused": True})

    return Starlette(routes=[
        Route("/", index, methods=["GET"]),
        Route("/api/connect", connect, methods=["POST"]),
        Route("/api/state", state, methods=["GET"]),
        Route("/api/feedback", feedback, methods=["POST"]),
        Route("/api/control", control, methods=["POST"]),
        Route("/api/leave", leave, methods=["POST"]),
    ])
