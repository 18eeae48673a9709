use std::str::FromStr;

/// An event-file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    Evt2,
    Evt3,
    Dat,
    Aedat4,
    Csv,
}

impl Format {
    pub const ALL: [Format; 5] = [Format::Evt2, Format::Evt3, Format::Dat, Format::Aedat4, Format::Csv];

    pub fn name(self) -> &'static str {
        match self {
            Format::Evt2 => "evt2",
            Format::Evt3 => "evt3",
            Format::Dat => "dat",
            Format::Aedat4 => "aedat4",
            Format::Csv => "csv",
        }
    }

    pub fn description(self) -> &'static str {
        match self {
            Format::Evt2 => "Prophesee EVT 2.0",
            Format::Evt3 => "Prophesee EVT 3.0",
            Format::Dat => "Prophesee DAT (Event2D)",
            Format::Aedat4 => "iniVation AEDAT 4",
            Format::Csv => "CSV/TXT t,x,y,p",
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "evt2" | "evt2.0" => Ok(Format::Evt2),
            "evt3" | "evt3.0" => Ok(Format::Evt3),
            "dat" => Ok(Format::Dat),
            "aedat4" | "aedat" => Ok(Format::Aedat4),
            "csv" | "txt" => Ok(Format::Csv),
            other => Err(format!("unknown format `{other}`: expected one of evt2, evt3, dat, aedat4, csv")),
        }
    }
}
