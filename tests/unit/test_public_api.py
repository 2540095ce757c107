"""The public API after the stages moved: ``import wfab`` stays light, every documented name resolves, and
designs saved or pickled in one process load in a fresh one that imported nothing but ``wfab``."""

import pickle
import subprocess
import sys

import numpy as np

import wfab as wf
from wfab.design_files import save_design

FRESH = [sys.executable, "-c"]


def run_fresh(code: str) -> str:
    done = subprocess.run([*FRESH, code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_import_wfab_loads_no_stage_numpy_or_warp():
    loaded = run_fresh("import sys, wfab; print(' '.join(sorted(sys.modules)))").split()
    heavy = [name for name in loaded if name.split(".")[0] in ("numpy", "warp", "trimesh", "scipy")
             or name.startswith(("wfab.design", "wfab.translation", "wfab.kernels", "wfab.compilers"))]
    assert not heavy, heavy


def test_help_imports_no_compiler():
    code = "import sys\nfrom wfab.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n" \
           "print(' '.join(sorted(sys.modules)))"
    loaded = run_fresh(code).split()
    assert not [n for n in loaded if n.startswith(("warp", "numpy", "wfab.compilers.inkjet", "wfab.kernels"))]


def test_every_public_name_resolves():
    missing = [name for name in wf.__all__ if getattr(wf, name, None) is None]
    assert not missing
    assert set(wf.__all__) <= set(dir(wf))
    assert wf.abs is wf.design.fields.abs_ and wf.models.registered()
    try:
        wf.no_such_name  # noqa: B018
    except AttributeError as error:
        assert "no_such_name" in str(error)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def _graded_lattice():
    shore = wf.linear(65, 85, (-8, 0, 0), (8, 0, 0))
    return wf.lattice(wf.box((20, 10, 6)), "gyroid", cell=4.0, thickness=0.8).with_attribute("shore_hardness", shore)


def test_a_saved_lattice_design_loads_in_a_fresh_process(tmp_path):
    design = _graded_lattice()
    path = save_design(design, tmp_path / "lattice.json")
    point = [1.0, 0.5, 0.25]
    here = wf.sample(design, np.array([point]), ["shore_hardness"])
    out = run_fresh(f"import wfab\nfrom wfab.design_files import load_design\nimport numpy as np\n"
                    f"d = load_design({str(path)!r})\nr = wfab.sample(d, np.array([{point}]), ['shore_hardness'])\n"
                    "print(d.key, float(r.sdf[0]), float(r.values['shore_hardness'][0]))")
    key, sdf, shore = out.split()
    assert key == design.key
    assert float(sdf) == float(here.sdf[0]) and float(shore) == float(here.values["shore_hardness"][0])


def test_a_pickled_translated_design_unpickles_in_a_fresh_process(tmp_path):
    design = wf.resolve(_graded_lattice(), {"volume_fractions"})
    path = tmp_path / "design.pickle"
    path.write_bytes(pickle.dumps(design))
    out = run_fresh(f"import pickle\nimport numpy as np\nd = pickle.loads(open({str(path)!r}, 'rb').read())\n"
                    "import wfab\nr = wfab.sample(d, np.array([[1.0, 0.5, 0.25]]), ['volume_fractions'])\n"
                    "print(d.key, ' '.join(f'{v:.6f}' for v in np.ravel(r.values['volume_fractions'])))")
    here = wf.sample(design, np.array([[1.0, 0.5, 0.25]]), ["volume_fractions"])
    assert out.split()[0] == design.key
    assert out.split()[1:] == [f"{v:.6f}" for v in np.ravel(here.values["volume_fractions"])]
