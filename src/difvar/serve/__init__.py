"""``difvar serve``: a web app to teach, fine-tune and try the robot, and the robot's HTTP API.

Modules: :mod:`~difvar.serve.app` (FastAPI app, pages, runner), :mod:`~difvar.serve.api`
(``/api/v1`` routes), :mod:`~difvar.serve.state` (what a server holds),
:mod:`~difvar.serve.robot` (a run acting, simulated worlds), :mod:`~difvar.serve.pair_store`
(the pairs folder), :mod:`~difvar.serve.uploads` (decoding uploads),
:mod:`~difvar.serve.jobs` / :mod:`~difvar.serve.worker` (fine-tuning in a worker process),
:mod:`~difvar.serve.settings` (limits and job options). Pages are in ``static/``.
"""
