"""Which settings keep a comparison from being resumed, named in the refusal."""

import copy
import json

from utsd.experiments.compare import resume_conflicts
from utsd.experiments.compare_config import CompareConfig


def stored(**changes):
    base = json.loads(json.dumps(CompareConfig().to_dict()))
    base.update(teachers=["human", "dr"], seeds=2, students=["ppo", "a2c"])
    base.update(changes)
    return base


def test_same_settings_and_additions_resume():
    earlier = stored()
    assert resume_conflicts(earlier, copy.deepcopy(earlier)) == []
    grown = stored(teachers=["human", "dr", "plr"], seeds=3, students=["ppo", "a2c", "dqn"])
    assert resume_conflicts(earlier, grown) == []


def test_changed_settings_are_named_down_to_the_sub_key():
    earlier = stored(mdp={"budget": 64, "horizon": 2})
    now = stored(mdp={"budget": 32, "horizon": 2}, domain="minigrid")
    assert resume_conflicts(earlier, now) == ["domain", "mdp.budget"]


def test_shrinking_what_was_run_is_named():
    earlier = stored()
    now = stored(teachers=["human"], seeds=1, students=["a2c", "ppo"])
    assert resume_conflicts(earlier, now) == [
        "teachers (dropped dr)",
        "seeds (fewer: 1 < 2)",
        "students (the earlier ones must come first, unchanged)",
    ]


def test_a_compared_teacher_keeps_its_options():
    earlier = stored()
    now = stored(teacher_options={"human": {"sequence": [2, 1]}})
    assert resume_conflicts(earlier, now) == ["teacher_options.human"]


def test_train_settings_matter_only_where_the_comparison_trains_a_teacher():
    # --workers is stored under train: a comparison that trains nothing resumes with any
    earlier, now = stored(train={"workers": 2}), stored(train={"workers": 1})
    assert resume_conflicts(earlier, now) == []
    learning = {"teachers": ["human", "minimax"]}
    assert resume_conflicts(
        stored(train={"workers": 2}, **learning), stored(train={"workers": 1}, **learning)
    ) == ["train.workers"]
    # a learning teacher given as a checkpoint is not trained here
    given = {**learning, "teacher_checkpoints": {"minimax": "ckpt/seed{seed}"}}
    assert (
        resume_conflicts(
            stored(train={"workers": 2}, **given), stored(train={"workers": 1}, **given)
        )
        == []
    )


def test_run_settings_may_change_until_a_held_out_run_is_made():
    earlier = stored(student_backend="sb3", lockstep_runs=0)
    now = stored(student_backend="auto", lockstep_runs=5)
    assert resume_conflicts(earlier, now) == ["lockstep_runs", "student_backend"]
    assert resume_conflicts(earlier, now, runs_made=False) == []
    assert resume_conflicts(earlier, stored(seed=3), runs_made=False) == ["seed"]
