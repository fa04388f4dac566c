"""The lab: the experiments' scenarios (§6), recorded signals, metrics, figures and the report.

Not the paper's equations (those are the library, ``comanip``) and not a service: nothing here
talks to Zenoh or MuJoCo, and no service imports it; the experiments' runner
(:mod:`comanip.services.experiments`) and the commands do. It moved here from the library
(issue 14), so the library holds the paper alone.

The runner records signals into a :class:`Recording` each robot tick; the functions of
:mod:`.metrics` turn a recording into the numbers of ``metrics.json``, :mod:`.plots` draws
Fig. 6–10 and :mod:`.report` sets them beside the paper's.
"""

from .json_files import read_metrics, write_json, write_metrics
from .recording import Recording

__all__ = ["Recording", "read_metrics", "write_json", "write_metrics"]
