#include "batch.hpp"

#include <iostream>

namespace ajar::cli {

void AddBatchOptions(CLI::App& sub, BatchArgs& args) {
  sub.add_option("INPUT", args.inputs, "Image files and/or folders (companions <stem>_right/_depth/_scan are found by stem)")
      ->required();
  sub.add_flag("-r,--recursive", args.recursive, "Descend into sub-folders");
  sub.add_option("-o,--out", args.out, "Output JSON Lines file ('-' = stdout)")->capture_default_str();
}

int RunBatch(const BatchArgs& args, const GlobalFlags& flags, const std::string& what,
             const std::function<FrameResult(const InputItem&)>& process) {
  std::vector<std::filesystem::path> paths(args.inputs.begin(), args.inputs.end());
  InputOptions opts;
  opts.recursive = args.recursive;
  const std::vector<InputItem> items = CollectInputs(paths, opts);
  if (items.empty()) {
    std::cerr << "no " << what << " found in the given inputs\n";
    return 1;
  }
  JsonlWriter writer(args.out);
  BatchReport report;
  Progress progress(items.size(), what, !flags.quiet);
  for (const auto& item : items) {
    FrameResult result;
    if (item.error) {
      result.image = item.image.string();
      result.error = *item.error;
    } else {
      try {
        result = process(item);
      } catch (const std::exception& e) {
        result = FrameResult{};
        result.error = e.what();
      }
      result.image = item.image.string();
    }
    writer.Write(result);
    report.Add(item.image.string(), result.error);
    progress.Tick(result.error.has_value());
  }
  progress.Finish();
  return report.Summarise(what);
}

}  // namespace ajar::cli
