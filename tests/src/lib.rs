//! Cross-process integration tests and the link emulator (issue 6).
