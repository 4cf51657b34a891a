//! Record-level reading of MCAP files that tolerates damage: the scan behind
//! `info` for files without a summary, `repair`, and `play`.
//!
//! An MCAP file is the 8-byte magic followed by records (`opcode: u8`,
//! `length: u64 LE`, body). [`RecordScanner`] yields them one by one with
//! their offsets and stops cleanly where the file ends mid-record (a recorder
//! that was killed), reporting where the last complete record ended.

use crate::error::IoContext;
use crate::{Error, Result};
use mcap::records::{op, Record};
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The 8 bytes every MCAP file starts (and ends) with.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// One raw record and where it starts in the file.
#[derive(Debug)]
pub struct RawRecord {
    pub offset: u64,
    pub opcode: u8,
    pub body: Vec<u8>,
}

impl RawRecord {
    /// Bytes the record takes in the file (opcode + length + body).
    pub fn len_in_file(&self) -> u64 {
        9 + self.body.len() as u64
    }
    /// Parses the body.
    pub fn parse(&self) -> mcap::McapResult<Record<'_>> {
        mcap::parse_record(self.opcode, &self.body)
    }
}

/// How a scan ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScanEnd {
    /// Reached the footer and the closing magic.
    Footer,
    /// The file ends exactly after a complete record, with no footer.
    CleanCut,
    /// The file ends inside a record starting at `offset` (`missing` bytes short).
    Truncated { offset: u64, missing: u64 },
}

/// Streams the records of an MCAP file.
#[derive(Debug)]
pub struct RecordScanner {
    path: PathBuf,
    reader: BufReader<std::fs::File>,
    pos: u64,
    len: u64,
    end: Option<ScanEnd>,
}

/// Opens `path` and checks the leading magic: an empty or non-MCAP file is a clear error.
pub fn open_checked(path: &Path) -> Result<(std::fs::File, u64)> {
    let mut f = std::fs::File::open(path).at(path)?;
    let len = f.metadata().at(path)?.len();
    if len == 0 {
        return Err(Error::Empty { path: path.into() });
    }
    let mut magic = [0u8; 8];
    let n = read_up_to(&mut f, &mut magic).at(path)?;
    if n < 8 || &magic != MAGIC {
        return Err(Error::NotMcap { path: path.into() });
    }
    Ok((f, len))
}

fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

impl RecordScanner {
    /// Opens `path` after the magic.
    pub fn open(path: &Path) -> Result<Self> {
        let (f, len) = open_checked(path)?;
        Ok(Self { path: path.into(), reader: BufReader::with_capacity(1 << 20, f), pos: 8, len, end: None })
    }

    /// File length in bytes.
    pub fn file_len(&self) -> u64 {
        self.len
    }

    /// Offset just past the last complete record read so far.
    pub fn position(&self) -> u64 {
        self.pos
    }

    /// How the scan ended (`None` while records remain).
    pub fn end(&self) -> Option<&ScanEnd> {
        self.end.as_ref()
    }

    /// Moves to `offset` (the start of a record found earlier).
    pub fn seek_to(&mut self, offset: u64) -> Result<()> {
        self.reader.seek(SeekFrom::Start(offset)).at(&self.path)?;
        self.pos = offset;
        self.end = None;
        Ok(())
    }

    /// The next complete record; `None` at the footer or at a truncation
    /// (see [`Self::end`]).
    pub fn next_record(&mut self) -> Result<Option<RawRecord>> {
        if self.end.is_some() {
            return Ok(None);
        }
        let offset = self.pos;
        let remaining = self.len.saturating_sub(offset);
        if remaining == 0 {
            self.end = Some(ScanEnd::CleanCut);
            return Ok(None);
        }
        if remaining < 9 {
            self.end = Some(ScanEnd::Truncated { offset, missing: 9 - remaining });
            return Ok(None);
        }
        let mut head = [0u8; 9];
        self.reader.read_exact(&mut head).at(&self.path)?;
        let opcode = head[0];
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&head[1..]);
        let body_len = u64::from_le_bytes(len8);
        if body_len > remaining - 9 {
            self.end = Some(ScanEnd::Truncated { offset, missing: body_len - (remaining - 9) });
            return Ok(None);
        }
        let mut body = vec![0u8; body_len as usize];
        self.reader.read_exact(&mut body).at(&self.path)?;
        self.pos = offset + 9 + body_len;
        if opcode == op::FOOTER {
            self.end = Some(ScanEnd::Footer);
        }
        Ok(Some(RawRecord { offset, opcode, body }))
    }
}

/// The records inside a chunk record (decompressed; CRC checked when present).
pub fn chunk_records(body: &[u8]) -> mcap::McapResult<Vec<(u8, Vec<u8>)>> {
    let Record::Chunk { header, data } = mcap::parse_record(op::CHUNK, body)? else {
        return Err(mcap::McapError::UnexpectedEoc);
    };
    let data: Vec<u8> = match header.compression.as_str() {
        "" => data.into_owned(),
        "zstd" => zstd_decompress(&data, header.uncompressed_size)?,
        other => return Err(mcap::McapError::UnsupportedCompression(other.into())),
    };
    if data.len() as u64 != header.uncompressed_size {
        return Err(mcap::McapError::UnexpectedEoc);
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(&data) != header.uncompressed_crc {
        return Err(mcap::McapError::BadChunkCrc {
            saved: header.uncompressed_crc,
            calculated: crc32fast::hash(&data),
        });
    }
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < data.len() {
        if data.len() - at < 9 {
            return Err(mcap::McapError::UnexpectedEoc);
        }
        let opcode = data[at];
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&data[at + 1..at + 9]);
        let n = u64::from_le_bytes(len8) as usize;
        let start = at + 9;
        if data.len() - start < n {
            return Err(mcap::McapError::UnexpectedEoc);
        }
        out.push((opcode, data[start..start + n].to_vec()));
        at = start + n;
    }
    Ok(out)
}

fn zstd_decompress(data: &[u8], uncompressed_size: u64) -> mcap::McapResult<Vec<u8>> {
    let mut out = Vec::with_capacity(uncompressed_size as usize);
    zstd::stream::read::Decoder::new(data).and_then(|mut d| d.read_to_end(&mut out)).map_err(mcap::McapError::Io)?;
    Ok(out)
}
