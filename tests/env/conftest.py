import pytest


@pytest.fixture(scope="session")
def carved_dir(tmp_path_factory):
    """Carved links of the default arm at a coarse sweep step, written once per session."""
    from tentacle.env import carving
    from tentacle.ik import Arm

    out = tmp_path_factory.mktemp("links")
    # carved and covered once per machine (env.carving's disk cache), written out here
    carved = carving.cached_carved_links(Arm(), carving.DEFAULT_HALF_WIDTH_M, 15.0)
    carving.write_carved_links(carved.links, out, carved.covers)
    return out
