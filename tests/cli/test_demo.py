from utsd.cli.demo import demo_config, verdict


def stats(length, final):
    return {"sequence_length_mean": length, "final_test_mean": final}


def test_demo_config_is_valid_and_uses_the_batched_backend_for_training():
    config = demo_config("bitflip", 48, 1)
    config.validate()
    assert config.teachers == ["human", "dr", "meta"] and len(config.students) == 2
    assert config.train["student_backend"] == "batched" and config.train["episodes"] == 48
    mdp = config.mdp_config(config.make_family())
    assert mdp.budget == 5000 and mdp.horizon == 12  # the domain's calibrated protocol
    assert demo_config("bitflip", None, None).train["episodes"] == 96


def test_verdict_reports_what_the_runs_show():
    shorter = {"teachers": {"meta": stats(9.0, 0.99), "human": stats(12.0, 0.98)}}
    assert verdict(shorter).startswith("The meta-teacher designed shorter sequences")
    worse = {"teachers": {"meta": stats(9.0, 0.80), "human": stats(12.0, 0.98)}}
    assert "generalize worse" in verdict(worse)
    same = {"teachers": {"meta": stats(12.0, 0.97), "human": stats(12.0, 0.98)}}
    assert "did not shorten" in verdict(same)
