"""scripts/interpolate_weights.py: the interpolated checkpoint is the lerp of the two, loads
as a network, and refuses checkpoints of different networks."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from draco_cli.train.export import load_checkpoint  # noqa: E402
from draco_cli.train.nets import DracoNet, NetConfig  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "interpolate_weights.py"
spec = importlib.util.spec_from_file_location("interpolate_weights", SCRIPT)
iw = importlib.util.module_from_spec(spec)
spec.loader.exec_module(iw)

TINY = {"width": 8, "decoder_width": 8, "nocs_decoder": True}


def checkpoint(seed: int, step: int, net: dict = TINY) -> dict:
    torch.manual_seed(seed)
    m = DracoNet(NetConfig(**net))
    return {"model": m.state_dict(), "net": NetConfig(**net).to_dict(), "step": step,
            "train": {"out": f"run{seed}", "stage": "nocs"}, "optimizer": {"state": {}}}


def test_interpolation_is_the_lerp_and_loads(tmp_path):
    base, tuned = checkpoint(0, 100), checkpoint(1, 40)
    torch.save(base, tmp_path / "a.pt")
    torch.save(tuned, tmp_path / "b.pt")
    assert iw.main([str(tmp_path / "a.pt"), str(tmp_path / "b.pt"), str(tmp_path / "c.pt"),
                    "--alpha", "0.25"]) == 0
    net, state = load_checkpoint(tmp_path / "c.pt")
    got = net.state_dict()
    floats = [k for k, t in tuned["model"].items() if t.is_floating_point()]
    assert floats
    for k in floats:
        want = 0.75 * base["model"][k] + 0.25 * tuned["model"][k]
        assert torch.allclose(got[k], want, atol=1e-6), k
    assert "optimizer" not in state and state["step"] == 40
    assert state["train"]["interpolation"] == {"alpha": 0.25, "base_step": 100,
                                               "base_train_out": "run0"}


@pytest.mark.parametrize("alpha, which", [(0.0, 0), (1.0, 1)])
def test_ends_are_the_two_checkpoints(alpha, which):
    pair = checkpoint(0, 1), checkpoint(1, 2)
    got = iw.interpolate(*pair, alpha)["model"]
    for k, t in pair[which]["model"].items():
        assert torch.equal(got[k], t), k


def test_different_networks_are_refused(tmp_path, capsys):
    torch.save(checkpoint(0, 1), tmp_path / "a.pt")
    torch.save(checkpoint(1, 1, {**TINY, "width": 16}), tmp_path / "b.pt")
    assert iw.main([str(tmp_path / "a.pt"), str(tmp_path / "b.pt"), str(tmp_path / "c.pt"),
                    "--alpha", "0.5"]) == 2
    assert "network configs differ" in capsys.readouterr().err
    assert not (tmp_path / "c.pt").exists()


def test_only_grafts_the_named_modules(tmp_path, capsys):
    base, other = checkpoint(0, 5), checkpoint(1, 7)
    got = iw.interpolate(base, other, 1.0, ("nocs_decoder", "nocs_head"))
    grafted = [k for k in got["model"] if k.split(".")[0] in ("nocs_decoder", "nocs_head")]
    assert grafted and len(grafted) < len(got["model"])
    for k, t in got["model"].items():
        want = other if k in grafted else base
        assert torch.equal(t, want["model"][k]), k
    assert got["train"]["interpolation"]["only"] == ["nocs_decoder", "nocs_head"]
    torch.save(base, tmp_path / "a.pt")
    torch.save(other, tmp_path / "b.pt")
    assert iw.main([str(tmp_path / "a.pt"), str(tmp_path / "b.pt"), str(tmp_path / "c.pt"),
                    "--alpha", "1", "--only", "nocs_decoder,wings"]) == 2
    assert "no module wings" in capsys.readouterr().err
    assert not (tmp_path / "c.pt").exists()
