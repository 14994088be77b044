"""The musculoskeletal arms: Thelen 2003 muscles (:mod:`.muscle`), their MuJoCo callbacks
(:mod:`.actuation`, :mod:`.cstruct`), any model's ``Physics`` (:mod:`.model`: N muscles, M joints
read from the MJCF), the paper arm's ``Physics`` and eq. 9 geometry (:mod:`.arm`), and the paper
arm's names (:mod:`.names`). Imports nothing else of ``ptl_mj``.

``load_physics(model)`` (:func:`ptl_mj.physics.model.load_physics`): ``None``/``"arm"`` the paper
arm, ``"arm26"`` OpenSim's Arm26, or a path to an MJCF.
"""


def __getattr__(name):  # load_physics without importing MuJoCo for ``import ptl_mj.physics.muscle``
    if name in ("load_physics", "Physics"):
        from ptl_mj.physics import model

        return getattr(model, name)
    raise AttributeError(f"module 'ptl_mj.physics' has no attribute {name!r}")
