"""The musculoskeletal arm: Thelen 2003 muscles (:mod:`.muscle`), their MuJoCo callbacks
(:mod:`.actuation`, :mod:`.cstruct`), the arm's ``Physics`` and eq. 9 geometry (:mod:`.arm`), and
the model's names (:mod:`.names`). Imports nothing else of ``ptl_mj``."""
