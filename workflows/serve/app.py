"""The web app of `spinup serve`: a Starlette ASGI app over one project folder (workflows.serve.project).

Loopback only (the server binds 127.0.0.1 and refuses other Host headers, against DNS rebinding); every
request that changes something must carry `X-Spinup: 1`, which a page on another site cannot send
without a CORS preflight this app never answers.
"""

from __future__ import annotations

import asyncio
import json
import os
from pathlib import Path
from typing import Any

from spinup.errors import SpinupError, UploadError, shown
from workflows.serve import builds, edits
from workflows.serve.project import CAMERAS, TEMPLATES, Project, check_target, plain_name

STATIC = Path(__file__).resolve().parent / "static"
PAGES = {"index.html": "text/html", "app.js": "text/javascript", "app.css": "text/css"}


async def receive(request, project: Project, field: str) -> Path:
    """Stream the request body to a temp file under DIR/.uploads/, stopping past the CLI's size bound."""
    cap = project.upload_cap(field)
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > cap:
        raise UploadError(f"{field} upload is {int(declared) / 1e6:.1f} MB, over the limit of {cap / 1e6:.1f} MB "
                          f"for a {field} file (SPINUP_MAX_INPUT_BYTES raises it)", 413)
    tmp = project.temp_upload()
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    size = 0
    try:
        with os.fdopen(fd, "wb") as f:
            async for chunk in request.stream():
                size += len(chunk)
                if size > cap:
                    raise UploadError(f"{field} upload is over the limit of {cap / 1e6:.1f} MB for a {field} file "
                                      "(SPINUP_MAX_INPUT_BYTES raises it)", 413)
                f.write(chunk)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


async def small_json(request) -> bytes:
    """Return a JSON request body, refused past the bound of a joints file (1 MB) before it is all read."""
    from spinup.job import input_cap

    cap, body = input_cap("joints"), b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > cap:
            raise UploadError(f"request body is over the limit of {cap / 1e6:.1f} MB for a joints file", 413)
    return body


def create_app(root: Path | str, jobs: int = 2):
    """Return the ASGI app serving the project folder `root`."""
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.middleware import Middleware
    from starlette.middleware.trustedhost import TrustedHostMiddleware
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, Response, StreamingResponse
    from starlette.routing import Route

    project = Project(root)
    running: dict[str, builds.Build] = {}

    def char_files(name: str) -> tuple[dict[str, Any], Path]:
        doc = project.read_job()
        ch = project.character(doc, name)
        return ch, project.inside(ch["drawing"])

    def prepare(name: str) -> dict[str, str]:
        return {"build": builds.start(project, running, "prepare", name, [name], "prepare", jobs).id}

    def page(request: Request):
        name = request.path_params.get("name", "index.html")
        if name not in PAGES:
            return JSONResponse({"error": "no such page"}, 404)
        return FileResponse(STATIC / name, media_type=PAGES[name], headers={"Cache-Control": "no-store"})

    def state(request: Request):
        doc = project.read_job()
        chars = []
        for ch in doc["characters"]:
            chars.append({"name": ch["name"], "mask": "mask" in ch, "joints": "joints" in ch,
                          "prepared": (project.out / ch["name"] / "prepare" / "overlay.png").is_file()})
        return JSONResponse({"project": str(project.root), "characters": chars, "motions": project.motions(),
                             "cameras": list(CAMERAS), "templates": list(TEMPLATES),
                             "preset": doc.get("preset", "default"),
                             "report": (project.out / "report" / "index.html").is_file(),
                             "chosen": {"motions": [m["name"] for m in doc["motions"]],
                                        "cameras": [c["name"] for c in doc.get("cameras", [])] or ["front"]}})

    async def upload_drawing(request: Request):
        name = plain_name(request.query_params.get("filename", ""))
        tmp = await receive(request, project, "drawing")
        return await run_in_threadpool(add_drawing, name, tmp)

    def add_drawing(name: str, tmp: Path):
        with open(tmp, "rb") as f:
            ext = "jpg" if f.read(3) == b"\xff\xd8\xff" else "png"
        rel = f"characters/{name}/drawing.{ext}"
        with project.lock:
            project.save_upload(rel, tmp, "drawing", "image")
            for old in ("mask.png", "char_cfg.yaml", "retarget.yaml", f"drawing.{'png' if ext == 'jpg' else 'jpg'}"):
                (project.root / "characters" / name / old).unlink(missing_ok=True)
            project.set_character(name, drawing=rel, mask=None, joints=None, retarget=None)
        return JSONResponse({"character": name, **prepare(name)})

    async def upload_motion(request: Request):
        name = plain_name(request.query_params.get("filename", ""))
        tmp = await receive(request, project, "bvh")
        await run_in_threadpool(project.save_upload, f"motions/{name}.bvh", tmp, "bvh", "bvh")
        return JSONResponse({"motion": name})

    def drawing(request: Request):
        _, path = char_files(request.path_params["name"])
        return FileResponse(path, headers={"Cache-Control": "no-store"})

    def current_mask(name: str) -> bytes:
        """The character's mask.png, else prepare's mask mapped back onto the drawing."""
        ch, path = char_files(name)
        if "mask" in ch:
            return project.inside(ch["mask"]).read_bytes()
        prep = project.out / name / "prepare"
        if not (prep / "mask.png").is_file():
            raise UploadError(f"character {name!r} is not prepared yet; expected its prepare to finish", 409)
        return edits.uncrop_mask(prep / "mask.png", prep / "joints.json", edits.image_size(path))

    def get_mask(request: Request):
        return Response(current_mask(request.path_params["name"]), media_type="image/png",
                        headers={"Cache-Control": "no-store"})

    async def put_mask(request: Request):
        name = request.path_params["name"]
        await run_in_threadpool(char_files, name)  # 404 before the body is read
        tmp = await receive(request, project, "mask")
        return await run_in_threadpool(save_mask, name, tmp)

    def save_mask(name: str, tmp: Path):
        _, path = char_files(name)
        try:
            data = edits.mask_png(tmp.read_bytes(), edits.image_size(path))
        finally:
            tmp.unlink(missing_ok=True)
        with project.lock:
            project.write(f"characters/{name}/mask.png", data)
            project.set_character(name, mask=f"characters/{name}/mask.png")
        return JSONResponse(prepare(name))

    def joints_doc(name: str) -> dict[str, Any]:
        ch, path = char_files(name)
        w, h = edits.image_size(path)
        if "joints" in ch:
            doc = edits.read_cfg(project.inside(ch["joints"]))
        elif (project.out / name / "prepare" / "joints.json").is_file():
            doc = edits.joints_from_prepare(project.out / name / "prepare" / "joints.json")
        else:
            raise UploadError(f"character {name!r} is not prepared yet; expected its prepare to finish", 409)
        names = {j["name"] for j in doc["skeleton"]}
        kind = next((k for k, (cfg, _) in TEMPLATES.items()
                     if names == {j["name"] for j in edits.read_cfg(edits.EXAMPLES / "characters" / cfg)["skeleton"]}),
                    "custom")
        return {**doc, "width": w, "height": h, "template": kind}

    def get_joints(request: Request):
        return JSONResponse(joints_doc(request.path_params["name"]))

    async def put_joints(request: Request):
        name = request.path_params["name"]
        await run_in_threadpool(char_files, name)  # 404 before the body is read
        try:
            doc = json.loads(await small_json(request))
        except ValueError:
            raise UploadError("joints upload is not JSON; expected {\"skeleton\": [...]}", 415) from None
        return await run_in_threadpool(save_joints, name, doc)

    def save_joints(name: str, doc: Any):
        _, path = char_files(name)
        size = edits.image_size(path)
        if isinstance(doc, dict) and "template" in doc:
            kind = str(doc["template"])
            try:
                mask = current_mask(name)  # the template is fitted into the mask as the page shows it
            except UploadError:
                mask = None
            doc = edits.template(kind, mask, size)
            retarget = TEMPLATES[kind][1]
        else:
            retarget = "keep"
        text = edits.cfg_yaml(doc, size)
        with project.lock:
            project.write(f"characters/{name}/char_cfg.yaml", text)
            fields: dict[str, Any] = {"joints": f"characters/{name}/char_cfg.yaml"}
            if retarget != "keep":
                if retarget:
                    src = edits.EXAMPLES / "characters" / retarget
                    project.write(f"characters/{name}/retarget.yaml", src.read_bytes())
                    fields["retarget"] = f"characters/{name}/retarget.yaml"
                else:
                    fields["retarget"] = None
            project.set_character(name, **fields)
        return JSONResponse(prepare(name))

    async def animate(request: Request):
        try:
            body = json.loads(await small_json(request))
            name, motions, cameras = body["character"], list(body["motions"]), list(body["cameras"])
        except (ValueError, KeyError, TypeError):
            raise UploadError("expected JSON {\"character\": ..., \"motions\": [...], \"cameras\": [...]}") from None
        check_target(name)
        return await run_in_threadpool(start_animate, name, motions, cameras)

    def start_animate(name: str, motions: list, cameras: list):
        with project.lock:
            project.character(project.read_job(), name)
            project.set_selection([str(m) for m in motions], [str(c) for c in cameras])
            build = builds.start(project, running, "animate", name, [name], None, jobs)
        return JSONResponse({"build": build.id})

    async def events(request: Request):
        build = running.get(request.path_params["id"])
        if build is None:
            return JSONResponse({"error": "no such build"}, 404)

        async def stream():
            i = 0
            while True:
                while i < len(build.events):
                    yield f"data: {json.dumps(build.events[i])}\n\n"
                    i += 1
                if build.done and i >= len(build.events):
                    return
                if await request.is_disconnected():
                    return
                await asyncio.sleep(0.1)

        return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})

    def files(request: Request):
        rel = request.path_params["path"]
        if "\0" in rel or "\\" in rel or rel.startswith("/") or any(p in ("", ".", "..") for p in rel.split("/")):
            raise UploadError(f"path {shown(rel, 80)!r} is not a plain relative path", 404)
        full = (project.out / rel).resolve()
        if not (full.is_relative_to(project.out.resolve()) and full.is_relative_to(project.root)) or not full.is_file():
            raise UploadError(f"no file {shown(rel, 80)!r} in the project's out/", 404)
        download = request.query_params.get("download") == "1"
        return FileResponse(full, headers={"Cache-Control": "no-store"},
                            filename=full.name if download else None)

    async def refuse(request: Request, exc: Exception):
        status = exc.status if isinstance(exc, UploadError) else 400
        return JSONResponse({"error": shown(str(exc), 600)}, status)

    name = r"{name:str}"
    routes = [Route("/", page), Route("/static/{name:str}", page), Route("/api/state", state),
              Route("/api/drawings", upload_drawing, methods=["POST"]),
              Route("/api/motions", upload_motion, methods=["POST"]),
              Route(f"/api/characters/{name}/drawing", drawing),
              Route(f"/api/characters/{name}/mask", get_mask),
              Route(f"/api/characters/{name}/mask", put_mask, methods=["POST"]),
              Route(f"/api/characters/{name}/joints", get_joints),
              Route(f"/api/characters/{name}/joints", put_joints, methods=["POST"]),
              Route("/api/animate", animate, methods=["POST"]),
              Route("/api/builds/{id:str}/events", events),
              Route("/files/{path:path}", files)]
    app = Starlette(routes=routes, exception_handlers={SpinupError: refuse},
                    middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=["127.0.0.1", "localhost"]),
                                Middleware(ChangeHeader)])
    app.state.project, app.state.builds = project, running
    return app


class ChangeHeader:
    """Refuse a request that changes something unless it carries X-Spinup: 1 (the page's fetches do)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive_, send):
        if scope["type"] == "http" and scope["method"] not in ("GET", "HEAD") \
                and dict(scope["headers"]).get(b"x-spinup") != b"1":
            from starlette.responses import JSONResponse

            await JSONResponse({"error": "a change needs the X-Spinup: 1 header (sent by the page)"}, 403)(
                scope, receive_, send)
            return
        await self.app(scope, receive_, send)
