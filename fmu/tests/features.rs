//! The FMU crate builds the library without its `parquet` feature (the FMUs write no time
//! series): asking that build for a Parquet time series is a usage error naming the feature,
//! and nothing is written.

use brakeblend::settings::TimeseriesFormat;
use brakeblend::timeseries::TimeseriesFile;
use brakeblend::Error;

#[test]
fn without_the_parquet_feature_a_parquet_time_series_is_a_usage_error() {
    let dir = std::env::temp_dir().join(format!("brakeblend-fmu-features-{}", std::process::id()));
    let err = TimeseriesFile::create_as(&dir, TimeseriesFormat::Parquet)
        .err()
        .expect("this build has no Parquet writer");
    assert!(matches!(err, Error::Usage(_)), "{err}");
    assert!(err.to_string().contains("`parquet` feature"), "{err}");
    assert!(!dir.exists(), "nothing written: {}", dir.display());
    // The CSV writer is there.
    let csv = TimeseriesFile::create_as(&dir, TimeseriesFormat::Csv).expect("csv");
    drop(csv);
    let _ = std::fs::remove_dir_all(&dir);
}
