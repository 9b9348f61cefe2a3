"""A Python client for colonyd and a reader of its result files.

Needs only Debian's python3-requests, python3-h5py, python3-numpy (and python3-matplotlib for
the plots). Put this folder's parent (python/) on sys.path, or run scripts from python/.

    from colony import Client, Result
    c = Client("http://127.0.0.1:8080")
    job = c.submit({"scene": "strip2d", "params": {"width": 40}, "stop": {"time": 0.5}})
    job.wait()                       # a progress bar on stderr
    r = job.result("out.h5")         # downloads result.h5 (and result.xmf), opens it
    t, front = r.observable("front_position")
    cells = r.cells(-1)              # the last snapshot: x, y, ux, uy, length, ... as arrays
    r.plot_front(); r.plot_snapshot(-1)
"""
from .client import Client, ColonyError, Job
from .result import Result

__all__ = ["Client", "ColonyError", "Job", "Result"]
