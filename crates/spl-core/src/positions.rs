//! The positions CSV every tool reads and writes (filled in by issue 18's
//! file contract).
