// SIGINT/SIGTERM handling for every earmag command.
//
// main() blocks both signals before any thread exists, so every thread
// (Fast DDS's included) inherits the mask and no handler ever runs inside
// DDS code. Commands that run until stopped wait for them synchronously with
// wait_for_stop(), which turns a Ctrl-C into an orderly shutdown.
#pragma once

namespace earmag::cli {

void block_stop_signals();
// Restores the default mask, for a child process before exec.
void unblock_stop_signals();
// Waits up to timeout_s for SIGINT/SIGTERM; returns the signal, or 0 on timeout.
int wait_for_stop(double timeout_s);
// Non-blocking check.
int poll_stop();
// For a batch command that does not poll (eval, import, replay --lockstep,
// plugins, field): a thread that waits for SIGINT/SIGTERM and then ends the
// process at once, "earmag <command>: interrupted" on stderr and exit code
// kExitInterrupted (130). An output recording being written is left as its
// .part file (docs/cli.md). Call once, from the command's callback.
void exit_promptly_on_stop(const char* command);

}  // namespace earmag::cli
