//! eventpro's operators, one module each, and the registry that lists them.
//!
//! Operators know nothing about files or Rerun except sinks (and file sources), which are the
//! only modules that touch the outside world.

pub mod batch;
pub mod erc;
pub mod filter;
pub mod localize;
pub mod metrics;
pub mod segment;
pub mod sinks;
pub mod sources;
pub mod speed;
pub mod stats;
pub mod transforms;

use std::sync::OnceLock;

use eventpro_graph::Registry;

/// Every operator this build knows.
pub fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| Registry {
        ops: vec![
            sources::file::SPEC,
            sources::sim::SPEC,
            sources::flight::SPEC,
            sources::ulog::SPEC,
            sources::truth::SPEC,
            transforms::roi::SPEC,
            transforms::merge::SPEC,
            filter::heatmap::SPEC,
            segment::kmeans::SPEC,
            batch::adaptive::SPEC,
            speed::cmax::SPEC,
            speed::eeppr::SPEC,
            speed::evtach::SPEC,
            speed::merge::SPEC,
            speed::measured::SPEC,
            metrics::speed_error::SPEC,
            erc::commands::SPEC,
            localize::ekf::SPEC,
            localize::kf_cv::SPEC,
            localize::lstm::SPEC,
            metrics::position_error::SPEC,
            stats::event_rate::SPEC,
            sinks::table::SPEC,
            sinks::model::SPEC,
            sinks::rerun::SPEC,
            sinks::rerun_flight::SPEC,
        ],
    })
}
