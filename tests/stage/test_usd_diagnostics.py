"""USD's own diagnostics through the CLI: one summary line per kind, all with --verbose.

The scene is a production-shaped fragment: a fuel whose material has two
UsdUVTexture shaders pointing at texture files that were never copied, and a
reference to a layer that is not there. Tests use ``capfd`` (file-descriptor
capture), so a raw line that USD prints from C++ would be seen.
"""
from __future__ import annotations

import threading
import warnings

from pxr import Tf

from usdfire import exitcodes as X
from usdfire.cli import main
from usdfire.stage import diagnostics as D

SCENE = '''#usda 1.0
(
    defaultPrim = "W"
    metersPerUnit = 1
    upAxis = "Z"
    startTimeCode = 1
    endTimeCode = 3
)
def Xform "W"
{
    def Mesh "M" (prepend apiSchemas = ["FireFuelAPI", "MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        rel material:binding = </W/Looks/Mat>
    }
    def Xform "Prop" (prepend references = @./props/missing_prop.usda@) {}
    def Scope "Looks"
    {
        def Material "Mat"
        {
            token outputs:surface.connect = </W/Looks/Mat/PBR.outputs:surface>
            def Shader "PBR"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = </W/Looks/Mat/Tex.outputs:rgb>
                token outputs:surface
            }
            def Shader "Tex"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @textures/window.jpg@
                float3 outputs:rgb
            }
            def Shader "Tex2"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @textures/door.jpg@
                float3 outputs:rgb
            }
        }
    }
    def FireIgnition "Ig"
    {
        rel fire:target = </W/M>
        point3f[] fire:points = [(0.5, 0.5, 0)]
    }
}
'''

TEXTURES = ("warning: USD: 2 texture(s) not found (textures/door.jpg, textures/window.jpg): surfaces "
            "bound to them render with primvars:displayColor")


def _scene(tmp_path):
    path = tmp_path / "scene.usda"
    path.write_text(SCENE)
    return path


def test_check_summarises_usd_warnings_once_per_kind(tmp_path, capfd):
    path = _scene(tmp_path)
    assert main(["check", str(path)]) == X.OK
    out, err = capfd.readouterr()
    assert "Warning: in" not in err and "Warning: in" not in out
    lines = out.splitlines()
    assert lines.count(TEXTURES.replace("warning: ", "warning: /: ")) == 1
    assert (f"warning: /: USD: 1 referenced layer(s) or file(s) not found ({tmp_path}/props/missing_prop.usda): "
            "what they hold is missing from the stage; a fuel inside one cannot burn") in lines
    # the same stage, the same bytes
    assert main(["check", str(path)]) == X.OK
    assert capfd.readouterr().out == out


def test_info_and_simulate_print_the_summary_on_stderr(tmp_path, capfd):
    path = _scene(tmp_path)
    assert main(["info", str(path)]) == X.OK
    _out, err = capfd.readouterr()
    assert TEXTURES in err.splitlines() and "Warning: in" not in err
    assert main(["simulate", str(path), "-o", str(tmp_path / "fire.usda"), "-q"]) == X.OK
    _out, err = capfd.readouterr()
    assert err.splitlines().count(TEXTURES) == 1 and "Warning: in" not in err


def test_verbose_lists_each_diagnostic(tmp_path, capfd):
    path = _scene(tmp_path)
    assert main(["info", str(path), "--verbose"]) == X.OK
    err = capfd.readouterr().err.splitlines()
    every = [ln for ln in err if ln.startswith("USD warning in _EnqueueDependency: Failed to resolve "
                                               "reference @textures/")]
    assert len(every) == 2                       # each once, however often USD repeated it
    assert TEXTURES in err


def test_a_warning_from_another_thread_is_collected_by_the_stderr_tap(capfd):
    with D.capture():
        with D.stderr_tap():
            t = threading.Thread(target=lambda: Tf.Warn("posted off the main thread"))
            t.start()
            t.join()
        found = D.drain()
    assert [(d.severity, d.text) for d in found] == [("warning", "posted off the main thread")]
    assert "posted off the main thread" not in capfd.readouterr().err


def test_python_warnings_are_one_line_without_source():
    """In a process of its own: pytest records warnings instead of printing them."""
    import subprocess
    import sys

    code = ("import warnings\n"
            "from usdfire.console import one_line_warnings\n"
            "def mesh_shape():\n"
            "    warnings.warn('/Looks/Wood: texture wood.png does not resolve; prims bound to it use '\n"
            "                  'primvars:displayColor', UserWarning)\n"
            "with one_line_warnings():\n"
            "    for _ in range(3):\n"
            "        mesh_shape()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0
    assert r.stderr == ("warning: /Looks/Wood: texture wood.png does not resolve; prims bound to it use "
                        "primvars:displayColor\n")


def test_classify_kinds():
    def kind(text):
        return D.classify(D.Diagnostic("warning", "f", text))
    assert kind("Failed to resolve reference @a/b.png@ with computed asset path @a/b.png@")[0].name == "texture"
    assert kind("Failed to resolve reference @a/b.usd@ with computed asset path")[0].name == "layer"
    assert kind("Could not open asset @x.mtlx:SDF_FORMAT_ARGS:target=usd@ for reference -- Cannot "
                "determine file format for @x.mtlx@")[:2][1] == "x.mtlx"
    assert kind("Ill-formed SdfPath </a/window.jpg>: syntax error")[0].name == "path"
    assert kind("something else")[0].name == "other"
