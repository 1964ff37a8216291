from crl2rt.experiment import speed


def test_the_speed_line_names_each_median_and_the_cpu():
    line = speed.describe({"edge_step_us": 11.04, "plant_step_us": 85.2, "learner_update_ms": 6.641,
                           "cpu": "AMD EPYC"})
    assert line == ("edge step 11.0 µs, plant step 85.2 µs, learner update 6.64 ms "
                    "(medians, one core, AMD EPYC)")


def test_the_cpu_model_is_a_name():
    assert isinstance(speed.cpu_model(), str) and speed.cpu_model()
