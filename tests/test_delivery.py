"""The built dashboard as a browser gets it: plotly in a chunk of its own, every asset
pre-compressed (brotli preferred, gzip, or plain — byte-identical once decoded), the hashed assets
cacheable for good and the page revalidated.  (The first load's time in Chromium is
bench/browser.py's.)"""

import gzip
import re

import pytest
from fastapi.testclient import TestClient

from handbench.api.app import FRONTEND_DIST, create_app
from handbench.api.settings import Settings
from handbench.api.static import accepted_encodings

pytestmark = pytest.mark.skipif(not (FRONTEND_DIST / "index.html").is_file(), reason="the dashboard is not built")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(Settings(data_dir=tmp_path_factory.mktemp("d"), import_sample=False)),
                    base_url="http://localhost") as c:
        yield c


def test_accept_encoding_is_parsed_with_its_weights():
    assert accepted_encodings("gzip, deflate, br, zstd") == {"gzip", "deflate", "br", "zstd"}
    assert accepted_encodings("br;q=0, gzip;q=0.5") == {"gzip"}
    assert accepted_encodings("br;q=zero, GZIP") == {"gzip"}
    assert accepted_encodings("") == set()


def test_plotly_is_split_from_the_app_and_both_come_compressed(client):
    page = client.get("/")
    assert page.status_code == 200 and page.headers["cache-control"] == "no-cache"
    scripts = re.findall(r'(?:src|href)="(/assets/[^"]+\.js)"', page.text)
    names = [s.rsplit("/", 1)[1] for s in scripts]
    app = [n for n in names if n.startswith("index-")]
    assert len(app) == 1 and not any(n.startswith("plotly-") for n in names), names  # plotly is not in the page
    # the app loads plotly itself, beside its own start (a dynamic import of a chunk of its own)
    lazy = re.findall(r'import\(`\./(plotly-[^`]+\.js)`\)', client.get(f"/assets/{app[0]}").text)
    assert len(lazy) == 1, lazy
    scripts.append(f"/assets/{lazy[0]}")
    for s in scripts:
        plain = client.get(s, headers={"Accept-Encoding": "identity"})
        assert plain.status_code == 200 and "content-encoding" not in plain.headers
        assert plain.headers["cache-control"] == "public, max-age=31536000, immutable"
        assert plain.headers["content-type"].startswith("text/javascript")
        if len(plain.content) < 1024:  # a tiny chunk (the bundler's runtime) is sent as it is
            assert "content-encoding" not in client.get(s, headers={"Accept-Encoding": "br"}).headers
            continue
        br = client.get(s, headers={"Accept-Encoding": "gzip, br"})
        assert br.headers["content-encoding"] == "br" and br.headers["vary"] == "Accept-Encoding"
        assert br.headers["content-type"] == plain.headers["content-type"]
        assert int(br.headers["content-length"]) < 0.35 * len(plain.content)  # JavaScript: ~4× smaller
        gz = client.get(s, headers={"Accept-Encoding": "gzip"})
        assert gz.headers["content-encoding"] == "gzip"
        assert gz.content == plain.content  # decoded by httpx
        with open(str(FRONTEND_DIST / s.lstrip("/")) + ".gz", "rb") as f:
            assert gzip.decompress(f.read()) == plain.content


def test_a_missing_asset_is_still_a_404(client):
    r = client.get("/assets/nope.js", headers={"Accept-Encoding": "br"})
    assert r.status_code == 404
