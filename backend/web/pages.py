"""Page routes of the dashboard. Each page is an HTML shell plus one small JS module that reads the
API with the user's token, so a page holds no data of its own and every page has a JSON twin (the
API call it makes, linked from the page). The pages need no auth: the data calls do."""
from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI, Request
from fastapi.responses import FileResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates

FRONTEND = Path(__file__).resolve().parent.parent.parent / "frontend"
templates = Jinja2Templates(directory=str(FRONTEND / "templates"))
router = APIRouter(include_in_schema=False)


def _plotly_js() -> tuple[Path, str]:
    """Plotly's bundle from the installed Python package (no CDN: the lab may be offline)."""
    import plotly

    return Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js", plotly.__version__


def _page(request: Request, template: str, page: str, **context):
    _, plotly_version = _plotly_js()
    settings = request.app.state.settings
    return templates.TemplateResponse(request, template, {
        "page": page, "plotly_src": f"/vendor/plotly-{plotly_version}.min.js",
        "viewer_port": settings.viewer_port, **context})


@router.get("/")
def home():
    return RedirectResponse("/results", status_code=307)


@router.get("/login")
def login(request: Request):
    return _page(request, "login.html", "login")


@router.get("/results")
def results(request: Request):
    return _page(request, "results.html", "results")


@router.get("/campaigns/{campaign}")
def campaign(request: Request, campaign: str):
    return _page(request, "campaign.html", "campaign", campaign=campaign)


@router.get("/trials")
def trials(request: Request):
    return _page(request, "trials.html", "trials")


@router.get("/trials/{trial_id}")
def trial(request: Request, trial_id: int):
    return _page(request, "trial.html", "trial", trial_id=trial_id)


@router.get("/jobs")
def jobs(request: Request):
    return _page(request, "jobs.html", "jobs")


@router.get("/jobs/{job_id}")
def job(request: Request, job_id: int):
    return _page(request, "job.html", "job", job_id=job_id)


@router.get("/experiments")
def experiments(request: Request):
    return _page(request, "experiments.html", "experiments")


@router.get("/experiments/{experiment_id}")
def experiment(request: Request, experiment_id: int):
    return _page(request, "experiment.html", "experiment", experiment_id=experiment_id)


@router.get("/annotate")
def annotate(request: Request):
    return _page(request, "annotate.html", "annotate")


@router.get("/users")
def users(request: Request):
    return _page(request, "users.html", "users")


@router.get("/compare")
def compare(request: Request):
    return _page(request, "compare.html", "compare")


@router.get("/favicon.ico")
def favicon():
    # browsers ask for it on every page; without it each page logs a 404
    return FileResponse(FRONTEND / "static" / "favicon.ico", media_type="image/x-icon",
                        headers={"Cache-Control": "public, max-age=86400"})


@router.get("/vendor/plotly-{version}.min.js")
def plotly_js(version: str):
    path, installed = _plotly_js()
    # The versioned name lets browsers cache it for good; a stale name still gets the installed file.
    return FileResponse(path, media_type="text/javascript",
                        headers={"Cache-Control": "public, max-age=31536000, immutable" if version == installed
                                 else "no-cache"})


def install(app: FastAPI) -> None:
    app.include_router(router)
    app.mount("/static", StaticFiles(directory=str(FRONTEND / "static")), name="static")
