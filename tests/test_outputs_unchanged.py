"""The shipped car model on draco_cli/examples gives the same bytes as before issue 14.

The digests were recorded from the code as it was before the pipeline layer
(commit e5189f6); a refactor that changes any PNG, PLY or pose JSON fails here.
Regenerate only for an intended change of outputs: ``python tests/test_outputs_unchanged.py``.
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import pytest

from draco_cli.cli.app import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "draco_cli" / "examples").glob("*.png"))
K = "draco-synth-128"

EXPECTED = {
    'airplane_a.overlay.png': '1748a8f03813a7f7805af7fa404a104fc19e2f5d00a18f306f9e6d9c3492921d',
    'airplane_a.pose.json': '815bcda2eaf73cfa0b3ac96c089f3edf973ccb672b01462f391c30b37f828286',
    'airplane_b.overlay.png': '89d6fbf320265e4aeee1cb8f17ddaeeb39bfa2e35e8759acd5ccb8d6b29a8fd4',
    'airplane_b.pose.json': '36796e693480aaf6fa77ae9346aa69e45e76e63eeec84fc62506960d08fdadf0',
    'airplane_c.overlay.png': 'fb10c1b506cb9d81cb3937719f60b4421eb49d3f035673f14e96aa1d1597656a',
    'airplane_c.pose.json': '8daf7677ebea5746d9a26a5797e7594f3551c401b6d3d88d46106446839d03a1',
    'car_a.overlay.png': 'afbbb8a0306d6c84c7deffd152a9daca382a6cece7e0cf0cc2c17504fb32d1af',
    'car_a.pose.json': 'd0ca896e938ba4d039a3cb0fbd7fa8682ac567fbf2949f44b8c4710261e0da2b',
    'car_b.overlay.png': '1138a72786ddb3df86d72c446341f2651b74d8e090ec4d8fec143a5396368d33',
    'car_b.pose.json': '9704e08b95055a7b8babea9556009e82f4014fb1f4eb6803fced629778e811e7',
    'car_c.overlay.png': '38f4a8d686b33850c7f35d0d2893eb46dda1653f91a08cfa316885e11ebd580f',
    'car_c.pose.json': 'cb5b01eb49f44857063c396b36d2e89f0a91fcb01e259a8bcc4ad1fee2a3b32f',
    'given.pose.json': '55a89ffb121cdbc0511bb2542ef5ce4db105c924802cfc0be7206625dc2130b7',
    'maps/airplane_a.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/airplane_a.depth.png': '1a14324d0ea44a692613620f6ff36b10055e18673beea9cfe09b2c357b961a48',
    'maps/airplane_a.mask.png': '1ffb3be3d8bb6631935c8086ee0dd1a915b4acdb5b0c69488171b98dbbded76d',
    'maps/airplane_a.nocs.png': '4ca070e1c1ee9c202882e8d1a23ebeea959be8951620ad5af9a670b046529382',
    'maps/airplane_a.rgb.png': '10cfd5944beaf452d841a62f32502f382f1de5c6af4203bb943b764f689e5052',
    'maps/airplane_b.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/airplane_b.depth.png': '3f77c9e5c76a6525962da87c0a26d6e4aa4d5a385c6b772337e5fc1744c6b5a9',
    'maps/airplane_b.mask.png': '1c79b2ce8b3a1083d34e252df5342ded3694c733acf9fbfe24bb7771214cfed8',
    'maps/airplane_b.nocs.png': '4191360ef7e1f833b0d0eaa7db5d1b0e140a7b7845a0daac7ac063df81ba4444',
    'maps/airplane_b.rgb.png': '25ef8bd83c79bedcb4008f4e50bd34edff9bde880fc66c50d2b42c964ba3a85e',
    'maps/airplane_c.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/airplane_c.depth.png': '52e8c1d56403cd5e6de486917518a257f844397419e50ba5f806b57ee9664bd8',
    'maps/airplane_c.mask.png': '33b6ea6cc6f7bf66d0bc8e58a957fe8af2ad4db225451526d842b2316958b21b',
    'maps/airplane_c.nocs.png': '3d4173438e7cda5309180dae17569129909b98988195af25c007a738373761c2',
    'maps/airplane_c.rgb.png': '86ff5868a14bd53b24b3c65392bd7c07245da6d0997b77a83079245861f240cd',
    'maps/car_a.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/car_a.depth.png': '303db417a9a3a2c2a35f4188b8230bc85a0be4da36fb36c487b6a41e22e65c1b',
    'maps/car_a.mask.png': 'd89fb4576b7ed83c06b44a23af5cd3c4e5e2611b25cdfb968591befabf7cbac8',
    'maps/car_a.nocs.png': 'ddf5159381b64c8eb7313d4f75a03e2c4b5e60b71eb1753467e1e4a7352fcfec',
    'maps/car_a.rgb.png': '767ac6269c8da049083132759e460ea22a781c5441a025f8711477d6b89c4418',
    'maps/car_b.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/car_b.depth.png': '679d294dcdcf64f51c2f8d974f42efca40500772507bcd5ad9bf665dfd7082b8',
    'maps/car_b.mask.png': '05137120b66664fac4c3e439daf348dfa8a19d1187c8b4926db97e7ce2f79067',
    'maps/car_b.nocs.png': 'a3e45b5a0a99bd99ede7ae0c01688fc716b61b54d921e8cdcbf389129ee6489f',
    'maps/car_b.rgb.png': '02a4f82ed66bf505a2128de53a31e2aa4c3a61761bb256f306c585fbebf7190f',
    'maps/car_c.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/car_c.depth.png': 'a34227633df8eedb1755245f10b961cb37c251cf6d6b8eb10ff37ca2f1771367',
    'maps/car_c.mask.png': '23cb6365304142a68c874f4ea456973aeb68ef88cc6997de52533b67580a4adb',
    'maps/car_c.nocs.png': 'cc33cbe6e4866178122afa11314d529dbeb59c07cd0433876ccbbcc72e60aa9d',
    'maps/car_c.rgb.png': '724a5f0a9737844ba23533af9373b4cc2fbe9447f357c7ea30e09ae311656f0a',
    'maps.ply': 'dc2291651b22259f6acfc0a492770c253ce23e4a59a7c536e5ee6cd714cd3efc',
    'one.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'one.depth.png': '2729670822fd9d74334f0a84e80db41e94a0707bd9f74329489dac21d8c21e60',
    'one.mask.png': 'fc216bbc5fd9c9c2e1157d43ccbbfea274985e3240643fa36f8acf56de644a9b',
    'one.nocs.png': 'dcdaaac8767f11da3e8a468deba47db38709fba7bdfc55ae8dd4dfff4e693a73',
    'photos.ply': '8a24c5db6683f53a2b66c7f5cb4f191233b5f838489e1e299bb08464000fb523',
}


def _sha(path: Path) -> str:
    """sha256 of the file; in JSON the checkout's path (pose JSON names its photo) reads
    <repo>, so that the digests hold in any clone."""
    data = path.read_bytes()
    if path.suffix == ".json":
        data = data.replace(str(ROOT).encode(), b"<repo>")
    return hashlib.sha256(data).hexdigest()


def make_outputs(tmp: Path) -> dict[str, str]:
    """Run predict, pose and fuse on the examples; {output name: sha256}."""
    def run(*argv):
        code = main([str(a) for a in argv])
        assert code in (0, None), (argv, code)

    out = tmp / "maps"
    run("predict", *EXAMPLES, "--out-dir", out, "-m", "car", "--threads", "1", "-q")
    run("predict", EXAMPLES[3], "--out", tmp / "one.nocs.png", "--depth", tmp / "one.depth.png",
        "--mask", tmp / "one.mask.png", "-K", K, "--refine", "--threads", "1", "-q")
    for img in EXAMPLES:
        run("pose", img, "-K", K, "--out", tmp / f"{img.stem}.pose.json",
            "--overlay", tmp / f"{img.stem}.overlay.png", "--threads", "1")
    run("pose", EXAMPLES[3], "-K", K, "--nocs", out / f"{EXAMPLES[3].stem}.nocs.png",
        "--out", tmp / "given.pose.json", "--threads", "1")
    cars = [p for p in EXAMPLES if p.name.startswith("car")]
    run("fuse", *cars, "-o", tmp / "photos.ply", "--threads", "1", "-q")
    run("fuse", *sorted(out.glob("car_*.nocs.png")), "-o", tmp / "maps.ply", "--voxel", "0.01",
        "-q")
    return {str(p.relative_to(tmp)): _sha(p) for p in sorted(tmp.rglob("*"))
            if p.is_file() and p.suffix in (".png", ".ply", ".json")}


def test_outputs_are_byte_identical(tmp_path, capsys):
    got = make_outputs(tmp_path)
    capsys.readouterr()
    assert got.keys() == EXPECTED.keys()
    changed = [k for k in got if got[k] != EXPECTED[k]]
    assert not changed, f"outputs changed: {changed}"


if __name__ == "__main__":      # print the table to paste above
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        table = make_outputs(Path(d))
    print("EXPECTED = {")
    for k, v in table.items():
        print(f"    {k!r}: {v!r},")
    print("}", file=sys.stdout)
