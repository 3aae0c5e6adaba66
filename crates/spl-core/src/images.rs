//! Image folders: which files are images, and the one natural frame order
//! every tool reads them in (filled in by issue 18's file contract).
