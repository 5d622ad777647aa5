"""The student simulator: teacher-MDP transitions on record (:mod:`~utsd.simulator.records`),
a probabilistic ensemble fitted on them (:mod:`~utsd.simulator.model`,
:mod:`~utsd.simulator.fit`), its fidelity on real sequences it never saw
(:mod:`~utsd.simulator.check`) and cheap real data to fit it on (:mod:`~utsd.simulator.collect`).
Simulated students are the student backend ``simulator:SIM`` (:mod:`utsd.students.simulated`).
"""
