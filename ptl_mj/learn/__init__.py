"""The learner (Algorithm 1): the improved Q-network (:mod:`.qnet`), configs (:mod:`.config`),
the compiled episode (:mod:`.episode`), the learner and its policy (:mod:`.learner`), training
runs (:mod:`.train`) and experiments of several runs (:mod:`.experiment`). Built on
:mod:`ptl_mj.suite` and :mod:`ptl_mj.physics`."""
