"""The compiled integrator (numba), in blocks named after what they compute:

``workspace``     the scratch arrays, allocated once per Simulation, with named rows;
``linear_solve``  the small dense inverse and the bordered tridiagonal solve;
``driveline``     the driveline block's matrices (doc/model.md s4);
``chain``         the bench's prescribed motion and the consistent chain's passes (doc/model.md s6);
``step``          one step: the state's forces, the step's rates, the ledger point, the solve;
``control``       the step-size control over each grid step, and ``advance``.
"""

from .control import advance, fill_locked_clutch, row_is_finite
from .step import STATUS_CLUTCH_SLIPS, STATUS_DIVERGED, STATUS_OK
from .workspace import LEDGER_SIZE, new_ledger, new_workspace

__all__ = ["advance", "fill_locked_clutch", "row_is_finite", "new_ledger", "new_workspace", "LEDGER_SIZE", "STATUS_OK", "STATUS_DIVERGED",
           "STATUS_CLUTCH_SLIPS"]
