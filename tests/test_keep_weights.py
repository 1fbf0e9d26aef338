"""scripts/keep_weights.py: the optimizer goes, everything else stays."""
import importlib.util
from pathlib import Path

import torch

_spec = importlib.util.spec_from_file_location(
    "keep_weights", Path(__file__).parents[1] / "scripts" / "keep_weights.py")
keep_weights = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(keep_weights)


def test_drops_only_the_optimizer(tmp_path):
    net = torch.nn.Linear(3, 2)
    opt = torch.optim.Adam(net.parameters())
    net(torch.ones(1, 3)).sum().backward()
    opt.step()
    src, out = tmp_path / "checkpoint.pt", tmp_path / "kept.pt"
    torch.save({"model": net.state_dict(), "optimizer": opt.state_dict(), "step": 7,
                "net": {"width": 3}}, src)
    assert keep_weights.main([str(src), str(out)]) == 0
    kept = torch.load(out, weights_only=False)
    assert set(kept) == {"model", "step", "net"}
    assert kept["step"] == 7 and kept["net"] == {"width": 3}
    for k, t in net.state_dict().items():
        assert torch.equal(kept["model"][k], t)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt", "kept.pt"]  # no temp left


def test_refuses_what_is_not_a_checkpoint(tmp_path, capsys):
    src = tmp_path / "other.pt"
    torch.save({"weights": 1}, src)
    assert keep_weights.main([str(src), str(tmp_path / "out.pt")]) == 1
    assert "not a draco training checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "out.pt").exists()
