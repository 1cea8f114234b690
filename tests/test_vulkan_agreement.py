"""The GPU path on a GPU backend: `--arch vulkan` on Mesa's software Vulkan (lavapipe, the CI's
driver) runs 200 steps of the README's cube at 1.5 mm (692 particles; the fragment meets the
plate at ~0.9 µs, so the steps include contact and plastic flow) and agrees with the CPU run of
the same case to f32 round-off growth.

What it compares against: the CPU reference run (tools/gpu_agreement.py, each arch in its own
process), not physics. On Vulkan the pair loop is the unbatched one GPUs take, compiled to
SPIR-V, so this catches what the CPU cannot: a kernel over Vulkan's storage-buffer limit
(tests/test_kernel_arguments.py), a backend that returns no neighbours or races, a silent fall
back to the CPU. The bound is the tool's: 10 x steps x eps(f32) relative to each quantity's
largest magnitude (summation order differs between the two pair loops, so not bitwise), and no
particle failed in one run and not in the other."""
import json

from conftest import VULKAN_MISSING, needs_tool, tool_module, vulkan_available

STEPS = 200


@needs_tool(vulkan_available(), VULKAN_MISSING)
def test_vulkan_run_agrees_with_the_cpu_to_f32_round_off(tmp_path):
    agreement = tool_module("gpu_agreement")
    record_path = tmp_path / "agreement.json"
    status = agreement.main(["--arch", "vulkan", "--dx", "1.5 mm", "--steps", str(STEPS),
                             "--json", str(record_path)])
    record = json.loads(record_path.read_text())
    # a Vulkan run that fell back to the CPU would compare the CPU with itself
    assert record["candidate_arch"] == "vulkan" != record["reference_arch"], record
    assert set(record["quantities"]) == {name for name, _ in agreement.QUANTITIES}
    # the tool's verdict: every quantity within its bound, no failed flag that differs
    assert status == 0 and record["within_bound"], record
