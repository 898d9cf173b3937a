"""The arm model a node holds, as parameters: the controller and the observer declare the
same `model_*` parameters (defaults: the paper's arm, manip_model.TwoLinkArm), which the
scenario's `model.arm` and `model.friction` set, apart from the plant's true arm
(`plant.arm`, `plant.friction`). By default the model has no friction and no payload: what
the true arm has beyond it is what the loop does not know (unless it learns it:
`model.learn`)."""
from __future__ import annotations

from manip_model import TwoLinkArm

from .paramspec import Param, of_length

_PAPER = TwoLinkArm()
#: parameter name -> (TwoLinkArm field, description, unit, minimum)
MODEL_ARM = {
    'model_l1': ('l1', 'link 1 length of the arm model this node holds', 'm', 1e-6),
    'model_l2': ('l2', 'link 2 length of the arm model', 'm', 1e-6),
    'model_m1': ('m1', 'mass at the end of link 1 of the arm model', 'kg', 1e-6),
    'model_m2': ('m2', 'mass at the end of link 2 of the arm model', 'kg', 1e-6),
    'model_gravity': ('g', 'gravitational acceleration of the arm model', 'm/s^2', 0.0),
    'model_coulomb_velocity': ('coulomb_velocity', "the model's Coulomb friction smoothing "
                               'velocity, c tanh(dq / this)', 'rad/s', 1e-9),
}
#: the model's friction per joint: parameter name -> (TwoLinkArm field, description, unit)
MODEL_FRICTION = {
    'model_viscous_friction': ('viscous', "the arm model's viscous friction per joint",
                               'N m s/rad'),
    'model_coulomb_friction': ('coulomb', "the arm model's Coulomb friction level per joint",
                               'N m'),
}


def model_arm_params() -> tuple[Param, ...]:
    return (*(Param(name, float(getattr(_PAPER, field)), doc, unit, minimum, 1e9)
              for name, (field, doc, unit, minimum) in MODEL_ARM.items()),
            *(Param(name, [float(v) for v in getattr(_PAPER, field)], doc, unit,
                    check=of_length(2, 0.0))
              for name, (field, doc, unit) in MODEL_FRICTION.items()))


def model_arm(p: dict) -> TwoLinkArm:
    """The TwoLinkArm of a resolved parameter set holding the `model_*` parameters."""
    return TwoLinkArm(**{field: p[name] for name, (field, *_) in MODEL_ARM.items()},
                      **{field: tuple(p[name]) for name, (field, *_) in MODEL_FRICTION.items()})
