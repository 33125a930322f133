#include "core/workflows/antera_workflow.h"

#include "core/util/error.h"
#include "core/util/sha256.h"
#include "core/workflows/inputs.h"

namespace skin::workflows {

void AnteraImportOptions::check() const {
  inputs.check();
  if (network && mode != AnteraMode::Augmented)
    fail("Antera import: the network ", *network,
         " estimates βm and Che given Cm and Ch: use mode augmented");
}

AnteraImportResult importAnteraExport(const AnteraImportOptions& o, const JobContext& ctx) {
  o.check();
  std::optional<SkinModel> ownModel;
  const SkinModel& model = modelFor(o.model, o.config, ownModel);
  std::optional<RigProfile> ownRig;
  const RigProfile& rig = rigFor(o.rig, o.rigFile, ownRig);
  // The network is checked before a LUT is built for it.
  std::optional<NnCascade> network;
  if (o.network) {
    network = NnCascade::load(*o.network);
    if (network->input != NnInput::Antera)
      fail(*o.network, ": trained for ", nnInputName(network->input), " input, not antera");
    network->requireCompatible(model, rig, *o.network);
  }
  const std::string& condition = rig.anteraIlluminant;
  const JobContext lutCtx = ctx.sub(0.0, 0.3, "LUT");
  const LutWithSource lut = !o.lutFile && o.lutProvider
                                ? o.lutProvider(condition, lutCtx)
                                : lutForCondition(o.lutFile, model, rig, condition, lutCtx, o.log);
  AnteraImportResult r;
  r.lutSource = lut.source;
  r.result = importAntera(model, rig, *lut.lut, o.inputs, o.mode, ctx.sub(0.3, 1.0, "importing"),
                          network ? &*network : nullptr);
  MapBundle& maps = r.result.maps;
  const AnteraInputs& in = o.inputs;
  maps.metadata["inputs_sha256"] =
      hashedInputs({in.albedo, in.pigmentation.path, in.redness.path, in.height});
  if (!lut.source.is_null()) maps.metadata["lut"]["source"] = lut.source;
  if (o.network) maps.metadata["network"]["file_sha256"] = sha256File(*o.network);
  if (o.output) writeMapBundle(*o.output, maps);
  return r;
}

}  // namespace skin::workflows
