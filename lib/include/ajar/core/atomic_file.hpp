// Whole-file outputs that are never seen half-written (issue 36): models, priors, rigs, scans,
// pictures. JSON Lines outputs are not written this way: each line is flushed as its input
// finishes, so a killed run keeps every finished line (JsonlWriter).
#pragma once

#include <filesystem>
#include <functional>
#include <ostream>
#include <string_view>

namespace ajar {

/// Writes a file so that no reader sees a partial one: `write` fills a temporary file beside
/// `path` (same folder, so the rename is atomic on POSIX file systems), which is flushed and
/// renamed over `path` only when complete. Throws std::runtime_error "PATH: cannot write (why)" /
/// "PATH: write failed" when the folder cannot be written or a write fails; the temporary file is
/// removed and an existing `path` is left as it was.
void WriteFileAtomically(const std::filesystem::path& path, const std::function<void(std::ostream&)>& write);

/// WriteFileAtomically with the bytes given.
void WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes);

}  // namespace ajar
