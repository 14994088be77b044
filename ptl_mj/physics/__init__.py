"""The musculoskeletal arms: Thelen 2003 muscles (:mod:`.muscle`), their MuJoCo callbacks
(:mod:`.actuation`, :mod:`.cstruct`), any model's ``Physics`` (:mod:`.model`: N muscles, M joints
read from the MJCF), the paper arm's ``Physics`` and eq. 9 geometry (:mod:`.arm`), and the paper
arm's names (:mod:`.names`). Imports nothing else of ``ptl_mj``.

``load_physics(model)``: ``None``/``"arm"`` the paper arm (as :class:`ptl_mj.physics.arm.Physics`),
``"arm26"`` OpenSim's Arm26, or a path to an MJCF (:func:`ptl_mj.physics.model.load_physics`).
"""


def load_physics(model=None, cls=None):
    """The paper arm (``None`` or ``"arm"``: :func:`ptl_mj.physics.arm.load_physics`, as
    :class:`ptl_mj.physics.arm.Physics` unless ``cls``) or any other model
    (:func:`ptl_mj.physics.model.load_physics`). MuJoCo is imported on the first call only."""
    if model is None or (isinstance(model, str) and model == "arm"):
        from ptl_mj.physics import arm

        return arm.load_physics(None, cls or arm.Physics)
    from ptl_mj.physics import model as models

    return models.load_physics(model, cls)


def __getattr__(name):  # Physics without importing MuJoCo for ``import ptl_mj.physics.muscle``
    if name == "Physics":
        from ptl_mj.physics import model

        return model.Physics
    raise AttributeError(f"module 'ptl_mj.physics' has no attribute {name!r}")
