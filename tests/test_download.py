"""Downloads against a local HTTP server on 127.0.0.1 serving fixture archives (with Range support)."""

import hashlib
import http.server
import threading
import zipfile

import pytest
from typer.testing import CliRunner

from stereodepth.cli.app import app
from stereodepth.datasets.download import archives, download
from stereodepth.datasets.discover import discover
from stereodepth.errors import ConfigError, FileFormatError


class Handler(http.server.BaseHTTPRequestHandler):
    files: dict = {}
    log: list = []

    def do_GET(self):  # noqa: N802
        name = self.path.lstrip("/")
        data = self.files.get(name)
        if data is None:
            self.send_error(404)
            return
        start = 0
        rng = self.headers.get("Range")
        if rng:
            start = int(rng.split("=")[1].split("-")[0])
            if start >= len(data):
                self.send_response(416)
                self.end_headers()
                return
            self.send_response(206)
            self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
        else:
            self.send_response(200)
        body = data[start:]
        # logged before the body goes out: the client may be done (and the test reading the log) as soon as it is
        self.log.append((name, rng, len(body)))
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


@pytest.fixture
def server(tmp_path):
    # a fixture archive holding one MiddEval3-style scene
    from bench_fixtures import middlebury2014_scene
    middlebury2014_scene(tmp_path / "src" / "MiddEval3" / "trainingQ" / "Art")
    archive = tmp_path / "MiddEval3-data-Q.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for f in sorted((tmp_path / "src").rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(tmp_path / "src").as_posix())
    data = archive.read_bytes()
    Handler.files = {"MiddEval3-data-Q.zip": data}
    Handler.log = []
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}", data
    httpd.shutdown()


def test_download_checksum_and_unpack(server, tmp_path):
    base, data = server
    digest = hashlib.sha256(data).hexdigest()
    url = f"{base}/MiddEval3-data-Q.zip"
    result = download("mid", tmp_path / "root", urls=[url], sha256=[digest])
    assert result["archives"][0]["sha256"] == digest
    scenes = discover(tmp_path / "root" / "mid").scenes
    assert [s.key for s in scenes] == ["middlebury2014/Art"]
    assert scenes[0].load().gt is not None
    # a second call neither downloads nor unpacks again
    n = len(Handler.log)
    download("mid", tmp_path / "root", urls=[url], sha256=[digest])
    assert len(Handler.log) == n


def test_resume_from_a_partial_file(server, tmp_path):
    base, data = server
    store = tmp_path / "root" / "archives"
    store.mkdir(parents=True)
    half = len(data) // 2
    (store / "MiddEval3-data-Q.zip.part").write_bytes(data[:half])
    download("mid", tmp_path / "root", urls=[f"{base}/MiddEval3-data-Q.zip"],
             sha256=[hashlib.sha256(data).hexdigest()])
    assert Handler.log == [("MiddEval3-data-Q.zip", f"bytes={half}-", len(data) - half)]  # only the rest sent
    assert (store / "MiddEval3-data-Q.zip").read_bytes() == data
    assert not (store / "MiddEval3-data-Q.zip.part").exists()


def test_bad_checksum_discards_the_download(server, tmp_path):
    base, _ = server
    with pytest.raises(FileFormatError, match="checksum of MiddEval3-data-Q.zip"):
        download("mid", tmp_path / "root", urls=[f"{base}/MiddEval3-data-Q.zip"], sha256=["0" * 64])
    store = tmp_path / "root" / "archives"
    assert not (store / "MiddEval3-data-Q.zip").exists() and not (store / "MiddEval3-data-Q.zip.part").exists()


def test_registry_entry_through_a_mirror_and_the_cli(server, tmp_path):
    base, data = server
    Handler.files["MiddEval3-GT0-Q.zip"] = data  # the GT archive of the fixture: the same scene again
    runner = CliRunner()
    res = runner.invoke(app, ["datasets", "download", "middlebury2014-Q", "--root", str(tmp_path / "r"),
                              "--base-url", base])
    assert res.exit_code == 0, res.output
    assert "sha256 " + hashlib.sha256(data).hexdigest() in res.output
    assert (tmp_path / "r" / "middlebury2014-Q" / "MiddEval3" / "trainingQ" / "Art" / "im0.png").is_file()
    missing = runner.invoke(app, ["datasets", "download", "mid", "--root", str(tmp_path / "r"),
                                  "--url", f"{base}/nope.zip"])
    assert missing.exit_code == 2 and "cannot download" in missing.output and "404" in missing.output
    listing = runner.invoke(app, ["datasets", "list"])
    assert listing.exit_code == 0 and "kitti2015" in listing.output and "data_scene_flow.zip" in listing.output


def test_overrides_are_checked():
    assert [a.filename for a in archives("kitti2015", base_url="http://m/x/")] == ["data_scene_flow.zip",
                                                                                   "data_scene_flow_calib.zip"]
    assert archives("kitti2015", base_url="http://m/x/")[0].url == "http://m/x/data_scene_flow.zip"
    with pytest.raises(ConfigError, match="unknown dataset"):
        archives("nope")
    with pytest.raises(ConfigError, match="one URL per archive"):
        archives("kitti2015", urls=["http://a/b.zip"])
    with pytest.raises(ConfigError, match="one per archive"):
        archives("kitti2012", sha256=["a", "b"])
