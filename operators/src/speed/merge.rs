//! `speed.merge`: one stream of speed estimates from up to four estimators, so methods run
//! side by side feed one scorer and one table. The runtime's fan-in orders messages by
//! sensor time (ties: the lower input), so the merged order is deterministic.

use eventpro_graph::{
    BuildContext, Message, NoParams, OpError, OpSpec, Operator, OperatorFactory, Outputs, PortSpec, PortType, Role, params_schema, prepare,
};

/// Port indices, in the order of `SPEC`'s lists.
const OUT_ESTIMATES: usize = 0;

pub const SPEC: OpSpec = OpSpec {
    name: "speed.merge",
    role: Role::Transform,
    doc: "Merges the estimates of up to four speed estimators (inputs a, b, c, d; b-d optional) into one stream.",
    inputs: &[
        PortSpec::new("a", PortType::SpeedEstimate, "estimates"),
        PortSpec::optional("b", PortType::SpeedEstimate, "estimates"),
        PortSpec::optional("c", PortType::SpeedEstimate, "estimates"),
        PortSpec::optional("d", PortType::SpeedEstimate, "estimates"),
    ],
    outputs: &[PortSpec::new("estimates", PortType::SpeedEstimate, "all inputs' estimates")],
    params_schema: params_schema::<NoParams>,
    prepare: prepare::<SpeedMerge>,
};

pub struct SpeedMerge;

impl OperatorFactory for SpeedMerge {
    type Params = NoParams;

    fn build(_: (), _ctx: &BuildContext) -> Result<Box<dyn Operator>, OpError> {
        Ok(Box::new(SpeedMerge))
    }
}

impl Operator for SpeedMerge {
    fn process(&mut self, _port: usize, msg: &Message, out: &mut Outputs) -> Result<(), OpError> {
        if let Message::Speed(_) = msg {
            out.emit(OUT_ESTIMATES, msg.clone());
        }
        Ok(())
    }
}
