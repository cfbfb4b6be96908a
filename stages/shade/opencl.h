// The OpenCL path of shade: any platform and device the ICD loader offers (PoCL's CPU device
// by default), the kernel of kernels/shade.cl built once per run.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "../../formats/files.h"

namespace amc {

// "1 slice", "3 slices": a launch's whole slices, as -v's launch lines count them.
inline std::string sliceCount(size_t n) { return std::to_string(n) + (n == 1 ? " slice" : " slices"); }
inline std::string computeUnitCount(unsigned n) { return std::to_string(n) + (n == 1 ? " compute unit" : " compute units"); }

struct ClDeviceInfo {
    int platform, device;
    std::string platformName, deviceName, type, version;
    unsigned computeUnits = 0;  // CL_DEVICE_MAX_COMPUTE_UNITS (PoCL's CPU device: its threads)
};
std::vector<ClDeviceInfo> listClDevices();

struct KernelStats {
    uint64_t launches = 0, pairs = 0;
    // The slices' columns, and those the kernel shaded: both kernels leave out a column hidden
    // from every receiver of its slice (visibleColumns).
    uint64_t columns = 0, columnsShaded = 0;
    double seconds = 0;                // kernel execution, from OpenCL profiling events
    std::vector<double> launchSeconds;  // each launch's
};

// Which kernels of kernels/shade.cl shade: shadeRows (one cluster at a time per work-item, for
// GPUs; point and virtual spherical lights) or shadeLanes and shadeLanesVsl (AMC_LANES clusters
// at a time in vector types, for CPU devices); Auto picks by the device type.
enum class ClKernel { Auto, Rows, Lanes };
ClKernel parseClKernel(const std::string& name);  // "auto" | "rows" | "lanes"; throws otherwise

class ClShader {
public:
    // spec: "" (the first CPU device, else the first device), an index "P:D" or "D" into
    // listClDevices(), or a substring of a device or platform name.
    explicit ClShader(const std::string& spec, ClKernel kernel = ClKernel::Auto);
    ~ClShader();
    const ClDeviceInfo& device() const { return info_; }
    // The kernel that shades point lights (vsl false) or virtual spherical lights: "shadeRows",
    // "shadeLanes" or "shadeLanesVsl".
    const char* kernelName(bool vsl) const { return !lanes_ ? "shadeRows" : vsl ? "shadeLanesVsl" : "shadeLanes"; }
    // Shades a batch of slices into radiance (indexed by receiver).
    // vslRadius non-empty: virtual spherical lights (as shadeSliceHost). The receivers are
    // uploaded once (a CPU device reads them in place) and reused while rcv is the same
    // ReceiverFile (address, count, id): one whose contents change in place between calls needs
    // a new ClShader, and rcv must not change while a launch runs.
    void shade(const ReceiverFile& rcv, const VplFile& vpls, const CutFile& cuts, const std::vector<SliceVisibility>& batch,
               std::vector<std::array<float, 3>>& radiance, const std::vector<float>& vslRadius = {}) {
        submit(rcv, vpls, cuts, batch, radiance, vslRadius);
        wait();
    }
    // The same in two steps, so that the caller reads the next batch while the device works:
    // submit gathers the batch (while the kernel before, if any, still runs), waits for the
    // kernel before, then uploads the batch and starts its kernel;
    // wait blocks until it is done and writes its radiance. rcv and radiance must stay alive
    // until then; the batch itself may go.
    // what: the batch as -v's launch line names it ("3 slices", "part 2 of 5 of slice 0"; empty:
    // its count of slices).
    // columns: for each entry of the batch, the columns of its slice that the kernels shade,
    // visibleColumns of the whole slice (a part of a slice, sliceRows, must get its slice's, so
    // that its receivers' sums are those the whole slice gives them); empty: each entry's own.
    void submit(const ReceiverFile& rcv, const VplFile& vpls, const CutFile& cuts, const std::vector<SliceVisibility>& batch,
                std::vector<std::array<float, 3>>& radiance, const std::vector<float>& vslRadius = {}, const std::string& what = "",
                const std::vector<std::vector<uint32_t>>& columns = {});
    void wait();
    const KernelStats& stats() const { return stats_; }

private:
    struct Impl;
    std::unique_ptr<Impl> p_;
    ClDeviceInfo info_;
    bool lanes_ = false;
    KernelStats stats_;
};

}  // namespace amc
