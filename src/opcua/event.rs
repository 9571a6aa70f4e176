//! `ResultEventType`: the event raised for every published piece, carrying the whole result
//! as the `LastResult` variables name it, so a client that subscribes to events misses no
//! piece even when it never acknowledges (the `LastResult` variables show the FIFO's head).

use opcua::nodes::{BaseEventType, Event, EventField};
use opcua::types::{
    AttributeId, ByteString, DateTime, NodeId, NumericRange, ObjectTypeId, QualifiedName, Variant,
};

/// The event type's node id string in the project's namespace.
pub const RESULT_EVENT_TYPE: &str = "ResultEventType";

/// One piece's result as an event: the base event's fields and one field per `LastResult`
/// variable (browse name → value).
#[derive(Debug)]
pub struct ResultEvent {
    base: BaseEventType,
    type_id: NodeId,
    fields: Vec<(String, Variant)>,
}

impl ResultEvent {
    /// The event of one piece: `fields` as [`super::model::last_result_values`] gives them,
    /// `time` the frame's, `source` the node it comes from.
    pub fn new(
        namespace: u16,
        time: DateTime,
        message: String,
        source: NodeId,
        fields: Vec<(String, Variant)>,
    ) -> Self {
        let type_id = NodeId::new(namespace, RESULT_EVENT_TYPE);
        let event_id = ByteString::from(uuid::Uuid::now_v7().as_bytes().to_vec());
        let mut base = BaseEventType::new(type_id.clone(), event_id, message, time);
        base.source_node = source;
        base.source_name = "Treadgauge".into();
        base.severity = 100;
        Self {
            base,
            type_id,
            fields,
        }
    }
}

impl EventField for ResultEvent {
    fn get_value(
        &self,
        attribute_id: AttributeId,
        index_range: &NumericRange,
        browse_path: &[QualifiedName],
    ) -> Variant {
        if let [field] = browse_path
            && let Some((_, value)) = self
                .fields
                .iter()
                .find(|(name, _)| name.as_str() == field.name.as_ref())
        {
            return value.clone();
        }
        self.base.get_value(attribute_id, index_range, browse_path)
    }
}

impl Event for ResultEvent {
    fn get_field(
        &self,
        type_definition_id: &NodeId,
        attribute_id: AttributeId,
        index_range: &NumericRange,
        browse_path: &[QualifiedName],
    ) -> Variant {
        // A select clause names the type it was written against: ours, or BaseEventType for
        // the fields every event has.
        if type_definition_id != &ObjectTypeId::BaseEventType && type_definition_id != &self.type_id
        {
            return self
                .base
                .get_field(type_definition_id, attribute_id, index_range, browse_path);
        }
        self.get_value(attribute_id, index_range, browse_path)
    }

    fn time(&self) -> &DateTime {
        self.base.time()
    }

    fn event_type_id(&self) -> &NodeId {
        self.base.event_type_id()
    }
}
