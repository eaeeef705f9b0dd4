import pytest


@pytest.fixture(scope="session")
def carved_dir(tmp_path_factory):
    """Carved links of the default arm at a coarse sweep step, written once per session."""
    from tentacle.env import carve_links
    from tentacle.ik import Arm

    out = tmp_path_factory.mktemp("links")
    carve_links(Arm(), step_deg=15.0, out_dir=out)
    return out
