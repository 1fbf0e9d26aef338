"""The shipped car model on draco_cli/examples gives the same bytes as before issue 14.

The digests were recorded from the code as it was before the pipeline layer
(commit e5189f6; the code after it gave the same), then again for the session-6 car
model (an intended change of outputs), and the pose JSONs once more when they gained
score, ambiguous and alternatives (issue 13; their other fields unchanged); a refactor
that changes any PNG, PLY or pose JSON fails here.
Regenerate only for an intended change of outputs: ``python tests/test_outputs_unchanged.py``.
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path


from draco_cli.cli.app import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "draco_cli" / "examples").glob("*.png"))
K = "draco-synth-128"

EXPECTED = {
    'airplane_a.overlay.png': 'd2eda2a1a88af799cc37de0e3b31b6fdeddb619e5a58eb4c2563ec5f94684d22',
    'airplane_a.pose.json': '7c802ba941fb8cc061ffa5860ef14473f2d5196f46e55e7cf71445c296d3ccd9',
    'airplane_b.overlay.png': 'c541e3be51284a27155a0208859ad66f74814934ab99f81d4ee98eaba0b03caa',
    'airplane_b.pose.json': 'd40b4652d185647142abfecb2ff5466e3a43a0cd3cf824365a40223a39d27221',
    'airplane_c.overlay.png': 'd960d9891f6d76017d9192aca708cf3424facf92660eda930bc6c20edae46b8c',
    'airplane_c.pose.json': '8685747db4c7a5ab0048a1f117a9616fef6e2ad7ee84a22d97946b2c788c6464',
    'car_a.overlay.png': '3cf4ccc066a699d118a3e192efbfebb7903b5ad42c3a50136edd8b4ebcd10a52',
    'car_a.pose.json': '72a0367f69919e132e68e741273fb125aff84e058a0e0e9930cad0adce4e671f',
    'car_b.overlay.png': '57936a20ed637554101714cb952b5e3e761af94dd3cca41cefc9ad29ed1f5d6a',
    'car_b.pose.json': '39d9d1b10ac8aed7cd3b7792336a23c000d08f3cc1274026e9258e264e0db375',
    'car_c.overlay.png': '016361fed802022f076f82b348f190aa5a10de97cb8b7d8cd702b44e744c5b73',
    'car_c.pose.json': 'af7b921a537ecd54b91b812927c24691a35357e70b352d34a18c8e935c8db7d1',
    'given.pose.json': '2d698042e57e66d6af54607ff4297133fde7dff7aa0b96f05bd8ef7e4b08696b',
    'maps/airplane_a.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/airplane_a.depth.png': '1df76d0aabf6e165590dfc4c2c01911e5bd4d609853acabd54f0476d44c38fc2',
    'maps/airplane_a.mask.png': '71640bbdf15221cceae8a8beec038db7cb61b7a1189b5556640da00db4aae64e',
    'maps/airplane_a.nocs.png': '7d4998d0654fc8c56a9277dfc847c679c1ce0c24d690e68733f1e8b0a0c0c731',
    'maps/airplane_a.rgb.png': '10cfd5944beaf452d841a62f32502f382f1de5c6af4203bb943b764f689e5052',
    'maps/airplane_b.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/airplane_b.depth.png': '80af0b1d3db36b9b1ec7977ae37f4797f909d9cd7fbb119cd9070004cb25f826',
    'maps/airplane_b.mask.png': 'fefd15cc8bf2d9c3729b23c6396b12294f42176f9fffbee98666b6605f61e009',
    'maps/airplane_b.nocs.png': 'f7e257bf18cc658cbbb9205f979021794b9c44781b8cda47f5488b8c14d2b530',
    'maps/airplane_b.rgb.png': '25ef8bd83c79bedcb4008f4e50bd34edff9bde880fc66c50d2b42c964ba3a85e',
    'maps/airplane_c.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/airplane_c.depth.png': 'a2cc8833ac682ef5dd88924a966e7c0212593dc17beef65e6519e7787ad3772e',
    'maps/airplane_c.mask.png': '4b0ab42186f07e7496c775b71042a83fa0cc53ce0ea09a5de0bdf5cdad596741',
    'maps/airplane_c.nocs.png': 'ac30fc0159d0bd202545ebaff6d2768f6554d173247d4bc387774247e1ffedad',
    'maps/airplane_c.rgb.png': '86ff5868a14bd53b24b3c65392bd7c07245da6d0997b77a83079245861f240cd',
    'maps/car_a.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/car_a.depth.png': 'c243d3d0569f9f7c18ac1257b8a1204ba3e47e16c7f81a5d4ab09fd4061e9c95',
    'maps/car_a.mask.png': 'da8dc69a27eda74466b671c61cff4cf1ceba3c54a4afb1401ffa4ba162f0159a',
    'maps/car_a.nocs.png': 'd772dfd46185315fbebc27a6336e940a5f9de80bde408713bad982354e5bc81c',
    'maps/car_a.rgb.png': '767ac6269c8da049083132759e460ea22a781c5441a025f8711477d6b89c4418',
    'maps/car_b.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/car_b.depth.png': 'd29df8da63cb36b241a9cec1236f0b80713cebfdf994743dda20252a947f3a18',
    'maps/car_b.mask.png': '5da9c1de9684058f59a867e48f2de440f3e0e9cc16544ed0c13e5f9a2a7c668b',
    'maps/car_b.nocs.png': '1f8c5e5b277189c89a8babb6753481312bb78f4f635b2c7520542ff2f3622c5f',
    'maps/car_b.rgb.png': '02a4f82ed66bf505a2128de53a31e2aa4c3a61761bb256f306c585fbebf7190f',
    'maps/car_c.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'maps/car_c.depth.png': '2e0d20e87df4a4e34b4617300d8326cf2e04b46e60aae8b229f86bc3a2580d3e',
    'maps/car_c.mask.png': '86cfc0705245ad224ee7b5be028546bf6f2c2f3e3342022b1d58ea07f99409d9',
    'maps/car_c.nocs.png': '1e86c957410ec1d5953e9fa5b9fccff55538772f4f7b8ccd17187f66e7065179',
    'maps/car_c.rgb.png': '724a5f0a9737844ba23533af9373b4cc2fbe9447f357c7ea30e09ae311656f0a',
    'maps.ply': 'b2896a4594187af8c7ed2304c2efb854431f668db215d801e52b426ea975948c',
    'one.depth.json': '18dbc9e27516dc803f1d66db5e91ff16c4747906dd3bdf5b7645022c5bfaf197',
    'one.depth.png': 'a6f4a7bbe99c55e03d95e01427501518b4a674b34e7a7759f186748e9767cb42',
    'one.mask.png': 'bb5d2164283adaa5fa62b480d0b306fb34ff3bd5cc2192fbb095c9268c3c5175',
    'one.nocs.png': 'd2af860f864b152a67556185f3156c2f9a86241ffba9beda593775a7d331a7ba',
    'photos.ply': 'd0c05198ca880a3433caa53932ec19df3f9e82950206778544e49da7d5e5fc72',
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
