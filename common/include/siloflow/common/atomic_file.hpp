#pragma once
// Files replaced atomically, also across a crash of the machine: the new file is
// written whole under a temporary name beside the old one, flushed to the disk
// (fsync) and renamed over it, so a reader, or the next start after a power cut,
// finds either the previous complete file or the new one, never half a file or an
// empty one. Used for the sim's state files and checkpoints, the collector's new
// recordings, the analyzer's report.json and fields.json and the study's status.
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace siloflow::common {

// Flushes the written file `path` to the disk. Throws std::system_error naming it.
void sync_to_disk(const std::filesystem::path& path);

// Replaces `path`: `write(tmp)` writes the whole new file at tmp = PATH + suffix; it is
// flushed and renamed over `path`. On any failure tmp is removed and the exception
// passes on (a failed flush or rename: std::system_error naming the file, its code the
// errno).
void replace_atomically(const std::filesystem::path& path, const std::function<void(const std::string& tmp)>& write,
                        std::string_view suffix = ".tmp");

// replace_atomically with `text` as the new file. Throws std::runtime_error naming the
// file when it cannot be written (no permission, disk full).
void write_text_atomically(const std::filesystem::path& path, std::string_view text);

// Why no file can be made in directory `dir` ("" when one can), found by making and
// removing one: access(W_OK) says yes to root in /sys or on a read-only mount.
std::string cannot_make_files_in(const std::filesystem::path& dir);

// An output directory, checked before any work: made (with its parents) when absent, and
// a file can be made in it. Throws std::invalid_argument "OPTION DIR: why".
void ensure_output_dir(const std::filesystem::path& dir, const std::string& option);

}  // namespace siloflow::common
