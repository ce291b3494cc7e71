"""benchmarks/dashboard.py: the TensorBoard dashboard as a PNG."""

from sb3_morl import CAPQL
from sb3_morl.common.callbacks import MOEvalCallback
from tests.conftest import PNG_MAGIC, load_script


def test_dashboard_png_from_the_event_file(tmp_path, tiny_kwargs):
    from sb3_morl.common.callbacks import DASHBOARD

    dashboard = load_script("dashboard")
    tiny_kwargs["learning_starts"] = 50  # two evaluations of 60 steps, both after gradient steps
    model = CAPQL("MultiInputPolicy", "mo-hopper-2obj-v5", tensorboard_log=str(tmp_path / "tb"), **tiny_kwargs)
    model.learn(120, callback=MOEvalCallback(eval_freq=60, n_weights=2, verbose=0))
    (run_dir,) = (tmp_path / "tb").iterdir()
    layout = dashboard.read_layout(run_dir)
    assert layout == {category: {title: spec[1] for title, spec in charts.items()} for category, charts in DASHBOARD.items()}
    out = dashboard.render(run_dir, tmp_path / "dashboard.png")
    assert out.read_bytes().startswith(PNG_MAGIC)
